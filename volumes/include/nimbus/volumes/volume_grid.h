// A regular grid of scalar samples (a CT/MRI scan, a simulation, a phantom).
//
// Samples are stored as float in data units whatever the source type
// (uint8, uint16, float32 are kept as `sourceType` for messages and
// presets). Index space: voxel (i, j, k) sits at integer coordinates, x
// fastest in memory. Volume space (the space an actor's Transform places):
// index space times `spacing` (metres per voxel), centred on the origin, so
// the grid spans [-extent/2, extent/2] with extent = (dims - 1) * spacing.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/result.h"

namespace nimbus {

enum class VoxelType { UInt8, UInt16, Int16, Float32 };
const char* voxelTypeName(VoxelType t);

// A box of integer grid positions (voxels, or bricks), both corners
// included; empty when hi < lo on some axis.
struct GridBox {
  glm::ivec3 lo{0}, hi{-1};
  bool empty() const { return glm::any(glm::lessThan(hi, lo)); }
  GridBox merged(const GridBox& o) const {
    if (empty()) return o;
    if (o.empty()) return *this;
    return GridBox{glm::min(lo, o.lo), glm::max(hi, o.hi)};
  }
  // Grown by r on every side, then clipped to [0, dims - 1].
  GridBox dilated(int r, const glm::ivec3& dims) const {
    if (empty()) return *this;
    return GridBox{glm::max(lo - r, glm::ivec3(0)), glm::min(hi + r, dims - 1)};
  }
  size_t count() const {
    if (empty()) return 0;
    const glm::ivec3 n = hi - lo + 1;
    return size_t(n.x) * size_t(n.y) * size_t(n.z);
  }
};

class VolumeGrid {
 public:
  // Refuses dimensions below 2 or above `kMaxVoxels` in total, before allocating.
  static constexpr uint64_t kMaxVoxels = uint64_t(1) << 31;  // 8 GiB of floats
  static Result<std::shared_ptr<VolumeGrid>> create(glm::ivec3 dims, vec3 spacing, VoxelType sourceType,
                                                    std::string source = "");

  glm::ivec3 dims() const { return dims_; }
  vec3 spacing() const { return spacing_; }
  vec3 extent() const { return vec3(dims_ - 1) * spacing_; }  // metres
  VoxelType sourceType() const { return sourceType_; }
  const std::string& source() const { return source_; }
  size_t voxelCount() const { return values_.size(); }

  size_t index(int x, int y, int z) const {
    return (size_t(z) * size_t(dims_.y) + size_t(y)) * size_t(dims_.x) + size_t(x);
  }
  float at(int x, int y, int z) const { return values_[index(x, y, z)]; }
  float& at(int x, int y, int z) { return values_[index(x, y, z)]; }
  std::vector<float>& values() { return values_; }
  const std::vector<float>& values() const { return values_; }

  // Trilinear sample at an index-space position, clamped to the grid.
  // Inline: it is the inner loop of every ray caster.
  float sample(const vec3& p) const {
    const vec3 q = glm::clamp(p, vec3(0.0f), maxIndex_);
    const glm::ivec3 i0 = glm::min(glm::ivec3(q), dims_ - 2);
    const vec3 f = q - vec3(i0);
    const size_t sy = size_t(dims_.x), sz = size_t(dims_.x) * size_t(dims_.y);
    const float* v = &values_[index(i0.x, i0.y, i0.z)];
    const float c00 = v[0] + f.x * (v[1] - v[0]);
    const float c10 = v[sy] + f.x * (v[sy + 1] - v[sy]);
    const float c01 = v[sz] + f.x * (v[sz + 1] - v[sz]);
    const float c11 = v[sz + sy] + f.x * (v[sz + sy + 1] - v[sz + sy]);
    const float c0 = c00 + f.y * (c10 - c00), c1 = c01 + f.y * (c11 - c01);
    return c0 + f.z * (c1 - c0);
  }

  // Finite range of the values; call after filling. Replaces NaN and
  // infinite voxels by the nearest finite bound (NaN by the minimum) and
  // returns how many there were, so loaders can report them.
  size_t finalize();
  float minValue() const { return min_; }
  float maxValue() const { return max_; }
  // The values between two quantiles (by default the 0.5th and 99.5th
  // percentiles), for mapping transfer-function presets: a few outliers
  // (a float scan's hot voxels, metal in CT) no longer squeeze the data into
  // the bottom of the range. The full range when the quantiles coincide.
  static constexpr double kRobustLow = 0.005, kRobustHigh = 0.995;
  std::pair<float, float> robustRange(double lowFraction = kRobustLow, double highFraction = kRobustHigh) const;

  // Bumped by every mutation through changed() (call it after writing
  // values(), then finalize() if the range may have moved): derived data
  // (gradients, bricks, masks) is keyed by grid identity and version, so an
  // edited grid never renders with stale data.
  uint64_t version() const { return version_; }
  // Any voxel may have changed: derived data is rebuilt.
  void changed();
  // Only the voxels in `written` changed: derived data is updated there
  // (gradients within their stencil of it, the bricks that hold it) and
  // copied elsewhere, bit for bit what a rebuild would give.
  void changed(const GridBox& written);
  // The voxels written since `version` (their bounding box; empty when
  // none), or nullopt when that is not known: a whole-grid change since, or
  // one older than the last kChangeHistory changes.
  std::optional<GridBox> changedSince(uint64_t version) const;
  static constexpr size_t kChangeHistory = 64;

  // Volume space <-> index space.
  vec3 indexToVolume(const vec3& p) const { return p * spacing_ - 0.5f * extent(); }
  vec3 volumeToIndex(const vec3& p) const { return (p + 0.5f * extent()) / spacing_; }

 private:
  glm::ivec3 dims_{0};
  vec3 maxIndex_{0.0f};  // dims - 1
  vec3 spacing_{1.0f};
  VoxelType sourceType_ = VoxelType::Float32;
  std::string source_;
  std::vector<float> values_;
  float min_ = 0.0f, max_ = 0.0f;
  uint64_t version_ = 0;
  struct Change {
    uint64_t version;  // the version this change made
    std::optional<GridBox> written;  // nullopt: the whole grid
  };
  std::deque<Change> changes_;  // the last kChangeHistory, oldest first
};

}  // namespace nimbus
