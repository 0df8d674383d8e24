// The two scalar fields of a cloud on a C-LOD lattice (paper 004): density
// f and light intensity g at every grid point.
//
// Lattice: (nx, ny, nz) points with n - 1 a multiple of 2^L on every axis,
// handled as a forest of cubic octrees of 2^L cells (the paper's 513x513x65
// density is 8 x 8 x 1 roots of 64^3 cells). Index space: point (i, j, k)
// at integer coordinates; a node of level l has 2^l cells per edge.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/result.h"

namespace nimbus {

class CloudField {
 public:
  // Fails unless every n - 1 is a positive multiple of a common 2^L, L >= 1.
  static Result<std::shared_ptr<CloudField>> create(glm::ivec3 dims, float cellSize, std::string source = "");

  glm::ivec3 dims() const { return dims_; }
  int rootLevel() const { return rootLevel_; }     // L
  glm::ivec3 roots() const { return (dims_ - 1) >> rootLevel_; }
  float cellSize() const { return cellSize_; }     // metres per cell in the cloud's own space
  const std::string& source() const { return source_; }
  size_t pointCount() const { return density_.size(); }

  size_t index(int x, int y, int z) const { return (size_t(z) * size_t(dims_.y) + size_t(y)) * size_t(dims_.x) + size_t(x); }
  size_t index(const glm::ivec3& p) const { return index(p.x, p.y, p.z); }
  std::vector<float>& density() { return density_; }
  const std::vector<float>& density() const { return density_; }
  std::vector<float>& light() { return light_; }
  const std::vector<float>& light() const { return light_; }
  float maxDensity() const { return maxDensity_; }
  float maxLight() const { return maxLight_; }
  // Recomputes the maxima after the fields change. Densities that are NaN,
  // infinite or beyond 1e9 become 0 (empty) first; returns how many.
  size_t updateRanges();

  // Trilinear density at an index-space point (for lighting and tests).
  float sampleDensity(const vec3& p) const;

  // Cloud space (metres, centred on the origin) <-> index space.
  vec3 extent() const { return vec3(dims_ - 1) * cellSize_; }
  vec3 indexToCloud(const vec3& p) const { return p * cellSize_ - 0.5f * extent(); }
  vec3 cloudToIndex(const vec3& p) const { return (p + 0.5f * extent()) / cellSize_; }

  // Changes whenever the fields change: derived data (lighting, errors) keys on it.
  uint64_t version() const { return version_; }
  void touch() { ++version_; }

 private:
  glm::ivec3 dims_{0};
  int rootLevel_ = 0;
  float cellSize_ = 1.0f;
  std::string source_;
  std::vector<float> density_, light_;
  float maxDensity_ = 0.0f, maxLight_ = 0.0f;
  uint64_t version_ = 0;
};

}  // namespace nimbus
