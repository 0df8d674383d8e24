// Height fields for the C-LOD terrain (Roettger et al. 1998; paper 004
// Sec. 6): a square grid of (2^n + 1)^2 samples, metres, row-major with
// row j along +z and column i along +x.
//
// Other sizes are resampled (bilinear) to the next 2^n + 1 per axis that
// holds them, and the spacing is adjusted so that the extent stays the same:
// no padded flat border shows in the picture, and every input sample's
// neighbourhood is kept (see resampleToPowerOfTwoPlusOne()).
#pragma once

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
  // `size` must be 2^n + 1 (n >= 1); heights.size() == size * size.
  HeightField(int size, float spacing, std::vector<float> heights, std::string source = "");

  int size() const { return size_; }
  float spacing() const { return spacing_; }      // metres between samples
  float extent() const { return spacing_ * float(size_ - 1); }
  int levels() const { return levels_; }          // n
  const std::string& source() const { return source_; }

  float at(int i, int j) const { return heights_[size_t(j) * size_t(size_) + size_t(i)]; }
  const std::vector<float>& heights() const { return heights_; }
  float minHeight() const { return min_; }
  float maxHeight() const { return max_; }
  // Bilinear height at grid coordinates (clamped to the grid).
  float sample(float gi, float gj) const;
  // Unit normal from central differences of the full-resolution samples.
  vec3 normal(int i, int j) const;

 private:
  int size_ = 0;
  int levels_ = 0;
  float spacing_ = 1.0f;
  float min_ = 0.0f, max_ = 0.0f;
  std::vector<float> heights_;
  std::string source_;
};

// True for 2^n + 1 with n >= 1.
bool isPowerOfTwoPlusOne(int n);

// A w x h raster (row-major, row 0 at z = 0) resampled bilinearly to
// (2^n + 1)^2 with 2^n + 1 >= max(w, h); the spacing is scaled so that the
// longer side keeps its extent (a non-square raster is stretched to square;
// callers warn). Exact when w == h == 2^n + 1.
HeightField resampleToPowerOfTwoPlusOne(int w, int h, const std::vector<float>& values, float spacing,
                                        std::string source);

}  // namespace nimbus
