#include "nimbus/engine/media_shadows.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace nimbus {

SunShadowMap SunShadowMap::build(const Medium& medium, const vec3& towardsSun, int resolution, int slices) {
  SunShadowMap m;
  const Aabb box = medium.bounds();
  if (box.empty() || resolution < 1 || slices < 1) return m;
  m.w_ = glm::normalize(towardsSun);
  const vec3 helper = std::abs(m.w_.y) < 0.9f ? vec3(0, 1, 0) : vec3(1, 0, 0);
  m.u_ = glm::normalize(glm::cross(helper, m.w_));
  m.v_ = glm::cross(m.w_, m.u_);
  vec3 lo(INFINITY), hi(-INFINITY);
  for (int c = 0; c < 8; ++c) {
    const vec3 p((c & 1) ? box.max.x : box.min.x, (c & 2) ? box.max.y : box.min.y, (c & 4) ? box.max.z : box.min.z);
    const vec3 q(glm::dot(p, m.u_), glm::dot(p, m.v_), glm::dot(p, m.w_));
    lo = glm::min(lo, q);
    hi = glm::max(hi, q);
  }
  m.n_ = resolution;
  m.k_ = slices;
  m.u0_ = lo.x;
  m.v0_ = lo.y;
  m.w0_ = lo.z;
  m.du_ = std::max(1e-6f, (hi.x - lo.x) / float(resolution));
  m.dv_ = std::max(1e-6f, (hi.y - lo.y) / float(resolution));
  m.dw_ = std::max(1e-6f, (hi.z - lo.z) / float(slices));
  m.tau_.assign(size_t(resolution) * size_t(resolution) * size_t(slices + 1), 0.0f);
  const float margin = 1e-3f * (hi.z - lo.z) + 1e-3f, length = (hi.z - lo.z) + 2.0f * margin;
  tbb::parallel_for(tbb::blocked_range<int>(0, resolution), [&](const tbb::blocked_range<int>& rows) {
    std::vector<MediumSegment> segs;
    for (int j = rows.begin(); j != rows.end(); ++j)
      for (int i = 0; i < resolution; ++i) {
        const float u = m.u0_ + (float(i) + 0.5f) * m.du_, v = m.v0_ + (float(j) + 0.5f) * m.dv_;
        const float start = m.w0_ - margin;  // w at t = 0
        const Ray ray{u * m.u_ + v * m.v_ + start * m.w_, m.w_};
        segs.clear();
        medium.segments(PixelRay{ray, -1, -1, true}, 0.0f, length, segs);
        float* out = &m.tau_[(size_t(j) * size_t(resolution) + size_t(i)) * size_t(slices + 1)];
        for (int k = 0; k <= slices; ++k) {
          const float t = (m.w0_ + float(k) * m.dw_) - start;  // the slice, as t along the ray
          double tau = 0.0;
          for (const MediumSegment& s : segs) {
            if (s.tFar <= t && !(s.tFar == s.tNear && s.tFar >= t)) continue;
            const double len = double(s.tFar) - double(s.tNear);
            const double part = len > 0.0 ? (double(s.tFar) - std::max(double(t), double(s.tNear))) / len : 1.0;
            tau += double(s.opticalDepth) * std::clamp(part, 0.0, 1.0);
          }
          out[k] = float(std::min(tau, 1.0e30));
        }
      }
  });
  return m;
}

float SunShadowMap::opticalDepth(const vec3& p) const {
  if (n_ == 0) return 0.0f;
  const float fu = (glm::dot(p, u_) - u0_) / du_ - 0.5f, fv = (glm::dot(p, v_) - v0_) / dv_ - 0.5f;
  if (!(fu >= -0.5f && fu <= float(n_) - 0.5f && fv >= -0.5f && fv <= float(n_) - 0.5f)) return 0.0f;
  const float fk = (glm::dot(p, w_) - w0_) / dw_;
  if (fk >= float(k_)) return 0.0f;  // above the medium: nothing towards the sun
  const float cu = std::clamp(fu, 0.0f, float(n_ - 1)), cv = std::clamp(fv, 0.0f, float(n_ - 1));
  const float ck = std::clamp(fk, 0.0f, float(k_));
  const int i0 = std::min(int(cu), n_ - 2 < 0 ? 0 : n_ - 2), j0 = std::min(int(cv), n_ - 2 < 0 ? 0 : n_ - 2);
  const int i1 = std::min(i0 + 1, n_ - 1), j1 = std::min(j0 + 1, n_ - 1);
  const int k0 = std::min(int(ck), k_ - 1), k1 = k0 + 1;
  const float au = cu - float(i0), av = cv - float(j0), ak = ck - float(k0);
  auto at = [&](int i, int j, int k) { return tau_[(size_t(j) * size_t(n_) + size_t(i)) * size_t(k_ + 1) + size_t(k)]; };
  auto slice = [&](int k) {
    return (1.0f - av) * ((1.0f - au) * at(i0, j0, k) + au * at(i1, j0, k)) +
           av * ((1.0f - au) * at(i0, j1, k) + au * at(i1, j1, k));
  };
  return (1.0f - ak) * slice(k0) + ak * slice(k1);
}

}  // namespace nimbus
