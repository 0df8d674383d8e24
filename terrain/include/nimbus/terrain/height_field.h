// Height fields for the C-LOD terrain (Roettger et al. 1998; paper 004
// Sec. 6): a square grid of (2^n + 1)^2 samples, metres, row-major with
// row j along +z and column i along +x, with a spacing per axis.
//
// Other sizes are resampled (bilinear) to the next 2^n + 1 that holds the
// longer side, on both axes, and each axis's spacing is adjusted so that its
// extent stays what the source had: a 257x129 raster of 10 m samples stays
// 2560 x 1280 m (the LOD grid covers the field; no padded border shows, and
// no axis is stretched). See resampleToPowerOfTwoPlusOne().
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/result.h"

namespace nimbus {

class HeightField {
 public:
  HeightField() = default;
  // `size` must be 2^n + 1 (n >= 1); heights.size() == size * size;
  // spacing (x, z) metres between samples, both positive.
  HeightField(int size, vec2 spacing, std::vector<float> heights, std::string source = "");
  HeightField(int size, float spacing, std::vector<float> heights, std::string source = "")
      : HeightField(size, vec2(spacing), std::move(heights), std::move(source)) {}

  int size() const { return size_; }
  vec2 spacing() const { return spacing_; }  // metres between samples along x and z
  vec2 extent() const { return spacing_ * float(size_ - 1); }  // metres along x and z
  // The C-LOD's block size per sample: the larger spacing, so that a
  // block's size never understates its reach on either axis.
  float blockSpacing() const { return std::max(spacing_.x, spacing_.y); }
  int levels() const { return levels_; }  // n
  const std::string& source() const { return source_; }
  // The raster as read, before resampling (size x size when none was needed).
  glm::ivec2 sourceSize() const { return sourceSize_; }

  float at(int i, int j) const { return heights_[size_t(j) * size_t(size_) + size_t(i)]; }
  const std::vector<float>& heights() const { return heights_; }
  float minHeight() const { return min_; }
  float maxHeight() const { return max_; }
  // Bilinear height at grid coordinates (clamped to the grid).
  float sample(float gi, float gj) const;
  // Unit normal from central differences of the full-resolution samples.
  vec3 normal(int i, int j) const;

 private:
  friend HeightField resampleToPowerOfTwoPlusOne(int, int, const std::vector<float>&, vec2, std::string);
  int size_ = 0;
  int levels_ = 0;
  vec2 spacing_{1.0f};
  glm::ivec2 sourceSize_{0};
  float min_ = 0.0f, max_ = 0.0f;
  std::vector<float> heights_;
  std::string source_;
};

// True for 2^n + 1 with n >= 1.
bool isPowerOfTwoPlusOne(int n);

// A w x h raster (row-major, row 0 at z = 0) with `spacing` (x, z) resampled
// bilinearly to (2^n + 1)^2 with 2^n + 1 >= max(w, h); each axis's spacing
// is scaled so that it keeps its extent, (w - 1) * spacing.x by
// (h - 1) * spacing.y. Exact when w == h == 2^n + 1.
HeightField resampleToPowerOfTwoPlusOne(int w, int h, const std::vector<float>& values, vec2 spacing,
                                        std::string source);

}  // namespace nimbus
