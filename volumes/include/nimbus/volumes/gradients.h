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

#include <memory>
#include <vector>

#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

struct GradientVolume {
  GradientEstimator estimator = GradientEstimator::CentralDifferences;
  glm::ivec3 dims{0};
  std::vector<vec3> gradient;  // index space, per voxel
  std::vector<float> filtered; // D of the regression (empty for central differences)
  float maxMagnitude = 0.0f;
  std::vector<float> sliceMax;  // the largest magnitude per z slice (updates redo only theirs)

  size_t bytes() const {
    return gradient.size() * sizeof(vec3) + (filtered.size() + sliceMax.size()) * sizeof(float);
  }
  size_t index(int x, int y, int z) const { return (size_t(z) * size_t(dims.y) + size_t(y)) * size_t(dims.x) + size_t(x); }
  // Trilinear interpolation of the gradient at an index-space position.
  vec3 sampleGradient(const vec3& p) const;
  // The value at p by the regression interpolation with weight w1 (filtered
  // values required).
  float sampleRegression(const vec3& p, float w1) const;
};

std::shared_ptr<GradientVolume> computeGradients(const VolumeGrid& grid, GradientEstimator estimator);

// After the voxels in `written` changed: recomputes the gradients (and
// filtered values) that read them, the box grown by the estimator's stencil
// radius (1, or 2 for the 5^3 regression), and the largest magnitude; the
// result equals computeGradients on the edited grid bit for bit. Returns the
// number of voxels recomputed.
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
