#include "nimbus/volumes/gradients.h"

#include "nimbus/engine/parallel.h"

#include <algorithm>
#include <cmath>

namespace nimbus {

std::vector<RegressionTap> regressionTaps(int radius) {
  std::vector<RegressionTap> taps;
  for (int z = -radius; z <= radius; ++z)
    for (int y = -radius; y <= radius; ++y)
      for (int x = -radius; x <= radius; ++x) {
        const int d2 = x * x + y * y + z * z;
        if (d2 == 0) continue;  // w13 = 0: the centre is not part of the fit
        taps.push_back({glm::ivec3(x, y, z), 1.0f / float(d2)});
      }
  return taps;
}

namespace {

// The largest magnitude of the slices z0 .. z1 into sliceMax, then of all
// slices into maxMagnitude (a maximum: the same whatever slices were redone).
void updateMaxMagnitude(GradientVolume& g, int z0, int z1) {
  g.sliceMax.resize(size_t(g.dims.z), 0.0f);
  const size_t slice = size_t(g.dims.x) * size_t(g.dims.y);
  parallelFor(z0, z1 + 1, 1, [&](IndexRange r) {
    for (int z = r.begin(); z != r.end(); ++z) {
      float m = 0.0f;
      for (size_t i = size_t(z) * slice; i < size_t(z + 1) * slice; ++i) m = std::max(m, glm::length(g.at(i)));
      g.sliceMax[size_t(z)] = m;
    }
  });
  g.maxMagnitude = *std::max_element(g.sliceMax.begin(), g.sliceMax.end());
}

// Central differences at the voxels of `box`, one-sided at the border.
void centralDifferences(const VolumeGrid& grid, const GridBox& box, GradientVolume& out) {
  const glm::ivec3 n = grid.dims();
  parallelFor(box.lo.z, box.hi.z + 1, 1, [&](IndexRange r) {
    for (int z = r.begin(); z != r.end(); ++z)
      for (int y = box.lo.y; y <= box.hi.y; ++y)
        for (int x = box.lo.x; x <= box.hi.x; ++x) {
          const int xm = std::max(x - 1, 0), xp = std::min(x + 1, n.x - 1);
          const int ym = std::max(y - 1, 0), yp = std::min(y + 1, n.y - 1);
          const int zm = std::max(z - 1, 0), zp = std::min(z + 1, n.z - 1);
          const vec3 g((grid.at(xp, y, z) - grid.at(xm, y, z)) / float(xp - xm),
                       (grid.at(x, yp, z) - grid.at(x, ym, z)) / float(yp - ym),
                       (grid.at(x, y, zp) - grid.at(x, y, zm)) / float(zp - zm));
          const size_t i = out.index(x, y, z);
          if (out.packed.empty()) {
            out.gradient[i] = g;
          } else {
            for (int c = 0; c < 3; ++c)
              out.packed[3 * i + size_t(c)] = int16_t(std::clamp(std::lround(g[c] / out.packedScale), -32767l, 32767l));
          }
        }
  });
}

// The regression fit at the voxels of `box`.
void regression(const VolumeGrid& grid, const std::vector<RegressionTap>& taps, const GridBox& box, GradientVolume& out) {
  const glm::ivec3 n = grid.dims();
  auto clampAt = [&](int x, int y, int z) {
    return grid.at(std::clamp(x, 0, n.x - 1), std::clamp(y, 0, n.y - 1), std::clamp(z, 0, n.z - 1));
  };
  // Diagonal normal equations: A = sum w f x / sum w x^2 (x, y, z alike by symmetry), D = sum w f / sum w.
  double sumW = 0.0, sumWx2 = 0.0, sumWy2 = 0.0, sumWz2 = 0.0;
  for (const RegressionTap& t : taps) {
    sumW += t.weight;
    sumWx2 += t.weight * t.offset.x * t.offset.x;
    sumWy2 += t.weight * t.offset.y * t.offset.y;
    sumWz2 += t.weight * t.offset.z * t.offset.z;
  }
  const vec3 wA(float(1.0 / sumWx2), float(1.0 / sumWy2), float(1.0 / sumWz2));
  const float wD = float(1.0 / sumW);
  parallelFor(box.lo.z, box.hi.z + 1, 1, [&](IndexRange r) {
    for (int z = r.begin(); z != r.end(); ++z)
      for (int y = box.lo.y; y <= box.hi.y; ++y)
        for (int x = box.lo.x; x <= box.hi.x; ++x) {
          vec3 g(0.0f);
          float d = 0.0f;
          for (const RegressionTap& t : taps) {
            const float f = clampAt(x + t.offset.x, y + t.offset.y, z + t.offset.z);
            g += (t.weight * f) * vec3(t.offset);
            d += t.weight * f;
          }
          out.gradient[out.index(x, y, z)] = g * wA;
          out.filtered[out.index(x, y, z)] = d * wD;
        }
  });
}

int stencilRadius(GradientEstimator e) { return e == GradientEstimator::Regression5 ? 2 : 1; }

GridBox wholeGrid(const glm::ivec3& dims) { return GridBox{glm::ivec3(0), dims - 1}; }

}  // namespace

std::shared_ptr<GradientVolume> computeGradients(const VolumeGrid& grid, GradientEstimator estimator, bool packed) {
  if (estimator != GradientEstimator::CentralDifferences) {
    auto r = computeRegression(grid, regressionTaps(stencilRadius(estimator)));
    r->estimator = estimator;
    return r;
  }
  auto out = std::make_shared<GradientVolume>();
  out->estimator = estimator;
  out->dims = grid.dims();
  const float range = grid.maxValue() - grid.minValue();
  if (packed && std::isfinite(range) && range > 0.0f) {
    out->packedRange = {grid.minValue(), grid.maxValue()};
    out->packedScale = range / 32767.0f;
    out->packed.assign(3 * grid.voxelCount() + 8, 0);
  } else {
    out->gradient.assign(grid.voxelCount(), vec3(0.0f));
  }
  centralDifferences(grid, wholeGrid(grid.dims()), *out);
  updateMaxMagnitude(*out, 0, out->dims.z - 1);
  return out;
}

std::shared_ptr<GradientVolume> computeRegression(const VolumeGrid& grid, const std::vector<RegressionTap>& taps) {
  auto out = std::make_shared<GradientVolume>();
  out->estimator = GradientEstimator::Regression3;
  out->dims = grid.dims();
  out->gradient.assign(grid.voxelCount(), vec3(0.0f));
  out->filtered.assign(grid.voxelCount(), 0.0f);
  regression(grid, taps, wholeGrid(grid.dims()), *out);
  updateMaxMagnitude(*out, 0, out->dims.z - 1);
  return out;
}

size_t updateGradients(GradientVolume& gradients, const VolumeGrid& grid, const GridBox& written) {
  if (!gradients.packed.empty() && gradients.packedRange != std::pair(grid.minValue(), grid.maxValue())) {
    gradients = std::move(*computeGradients(grid, gradients.estimator, true));  // a new scale: every voxel
    return grid.voxelCount();
  }
  const GridBox box = written.dilated(stencilRadius(gradients.estimator), grid.dims());
  if (box.empty()) return 0;
  if (gradients.estimator == GradientEstimator::CentralDifferences)
    centralDifferences(grid, box, gradients);
  else
    regression(grid, regressionTaps(stencilRadius(gradients.estimator)), box, gradients);
  updateMaxMagnitude(gradients, box.lo.z, box.hi.z);
  return box.count();
}

vec3 GradientVolume::sampleGradient(const vec3& p) const {
  const vec3 q = glm::clamp(p, vec3(0.0f), vec3(dims - 1));
  const glm::ivec3 i0 = glm::min(glm::ivec3(q), dims - 2);
  const vec3 f = q - vec3(i0);
  const size_t sx = 1, sy = size_t(dims.x), sz = size_t(dims.x) * size_t(dims.y);
  const size_t i = index(i0.x, i0.y, i0.z);
  auto v = [&](size_t k) { return at(i + k); };
  const vec3 c00 = glm::mix(v(0), v(sx), f.x), c10 = glm::mix(v(sy), v(sy + sx), f.x);
  const vec3 c01 = glm::mix(v(sz), v(sz + sx), f.x), c11 = glm::mix(v(sz + sy), v(sz + sy + sx), f.x);
  return glm::mix(glm::mix(c00, c10, f.y), glm::mix(c01, c11, f.y), f.z);
}

float GradientVolume::sampleRegression(const vec3& p, float w1) const {
  const vec3 q = glm::clamp(p, vec3(0.0f), vec3(dims - 1));
  const glm::ivec3 i0 = glm::min(glm::ivec3(q), dims - 2);
  const vec3 f = q - vec3(i0);
  float f1 = 0.0f, f2 = 0.0f;
  for (int c = 0; c < 8; ++c) {
    const glm::ivec3 o((c & 1), (c >> 1) & 1, (c >> 2) & 1);
    const float w = (o.x ? f.x : 1.0f - f.x) * (o.y ? f.y : 1.0f - f.y) * (o.z ? f.z : 1.0f - f.z);
    const size_t i = index(i0.x + o.x, i0.y + o.y, i0.z + o.z);
    f1 += w * filtered[i];
    // The corner's plane equation D + g . (p - corner), evaluated at the sample.
    f2 += w * (filtered[i] + glm::dot(gradient[i], f - vec3(o)));
  }
  return w1 * f1 + (1.0f - w1) * f2;
}

}  // namespace nimbus
