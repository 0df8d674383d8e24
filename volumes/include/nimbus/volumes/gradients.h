// Gradient estimators for shading (index space: per voxel step).
//
// - Central differences: g = (f(x+1) - f(x-1)) / 2, one-sided at the border.
// - 4D linear regression (paper 000, Sec. 4.4): fit f ~ A x + B y + C z + D
//   over the 3^3 or 5^3 neighbourhood with weights w = 1/d^2 (centre weight
//   0). With symmetric weights on the isotropic grid the normal equations
//   are diagonal, so A = sum w f x / sum w x^2, ..., D = sum w f / sum w: a
//   convolution. (A, B, C) is the gradient and D a filtered value consistent
//   with it; D replaces the data for sampling. At the border the
//   neighbourhood is clamped (replicated voxels), where the fit is only
//   approximate.
// - Regression interpolation (000, Sec. 4.4.3, option b): at a sample,
//   f = w1 f1 + (1 - w1) f2 with f1 the trilinear interpolation of D and f2
//   the trilinear interpolation of the 8 corners' plane equations evaluated
//   at the sample; w1 = 1 is trilinear, the paper's default w1 = 0.5.
#pragma once

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

struct GradientVolume {
  GradientEstimator estimator = GradientEstimator::CentralDifferences;
  glm::ivec3 dims{0};
  // Index space, per voxel: in `gradient` as floats, or (central
  // differences, packed) in `packed` as 16-bit components, component c of
  // voxel i being packed[3 i + c] * packedScale: 6 bytes a voxel instead of
  // 12, with 8 more at the end for the 8-wide loads (simd::sampleGradients).
  // The scale is the grid's value range over 32767 (packedRange), which
  // bounds every component: an interior difference is at most half the
  // range, a one-sided one at the border the range. So nothing saturates,
  // and a component is within half a step of its float (0.0039 for 8-bit
  // data, against the gradients of 10 to 100 a voxel at tissue borders).
  std::vector<vec3> gradient;
  std::vector<int16_t> packed;
  float packedScale = 0.0f;
  std::pair<float, float> packedRange{0.0f, 0.0f};  // the grid's (min, max) the scale was made for
  std::vector<float> filtered; // D of the regression (empty for central differences)
  float maxMagnitude = 0.0f;
  std::vector<float> sliceMax;  // the largest magnitude per z slice (updates redo only theirs)

  size_t bytes() const {
    return gradient.size() * sizeof(vec3) + packed.size() * sizeof(int16_t) +
           (filtered.size() + sliceMax.size()) * sizeof(float);
  }
  size_t index(int x, int y, int z) const { return (size_t(z) * size_t(dims.y) + size_t(y)) * size_t(dims.x) + size_t(x); }
  // The gradient at voxel i (from either store).
  vec3 at(size_t i) const {
    if (packed.empty()) return gradient[i];
    return vec3(float(packed[3 * i]), float(packed[3 * i + 1]), float(packed[3 * i + 2])) * packedScale;
  }
  // Trilinear interpolation of the gradient at an index-space position.
  vec3 sampleGradient(const vec3& p) const;
  // The value at p by the regression interpolation with weight w1 (filtered
  // values required).
  float sampleRegression(const vec3& p, float w1) const;
};

// `packed`: central differences in 16-bit components (above; the
// regression's are floats whatever it says, and so are the gradients of a
// grid whose range is not finite and positive).
std::shared_ptr<GradientVolume> computeGradients(const VolumeGrid& grid, GradientEstimator estimator, bool packed = false);

// After the voxels in `written` changed: recomputes the gradients (and
// filtered values) that read them, the box grown by the estimator's stencil
// radius (1, or 2 for the 5^3 regression), and the largest magnitude; the
// result equals computeGradients on the edited grid bit for bit (packed
// gradients whose grid's range moved are all recomputed: their scale
// moves with it). Returns the number of voxels recomputed.
size_t updateGradients(GradientVolume& gradients, const VolumeGrid& grid, const GridBox& written);

// The regression with explicit weights, for tests and experiments: taps are
// neighbour offsets with their weights (symmetric, so the normal equations
// stay diagonal). The 6 face neighbours with weight 1 give central differences.
struct RegressionTap {
  glm::ivec3 offset;
  float weight;
};
std::vector<RegressionTap> regressionTaps(int radius);  // 1/d^2 weights over (2r+1)^3, centre excluded
std::shared_ptr<GradientVolume> computeRegression(const VolumeGrid& grid, const std::vector<RegressionTap>& taps);

}  // namespace nimbus
