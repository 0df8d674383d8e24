#include "nimbus/engine/media_shadows.h"

#include "nimbus/engine/parallel.h"

#include <algorithm>
#include <cmath>

namespace nimbus {

void sunSpaceBasis(const vec3& towardsSun, vec3& u, vec3& v, vec3& w) {
  w = glm::normalize(towardsSun);
  const vec3 helper = std::abs(w.y) < 0.9f ? vec3(0, 1, 0) : vec3(1, 0, 0);
  u = glm::normalize(glm::cross(helper, w));
  v = glm::cross(w, u);
}

void sunSpaceBounds(const Aabb& box, const vec3& u, const vec3& v, const vec3& w, vec3& lo, vec3& hi) {
  lo = vec3(INFINITY);
  hi = vec3(-INFINITY);
  for (int c = 0; c < 8; ++c) {
    const vec3 p((c & 1) ? box.max.x : box.min.x, (c & 2) ? box.max.y : box.min.y, (c & 4) ? box.max.z : box.min.z);
    const vec3 q(glm::dot(p, u), glm::dot(p, v), glm::dot(p, w));
    lo = glm::min(lo, q);
    hi = glm::max(hi, q);
  }
}

SunShadowMap SunShadowMap::build(const Medium& medium, const vec3& towardsSun, int resolution, int slices) {
  SunShadowMap m;
  const Aabb box = medium.bounds();
  if (box.empty() || resolution < 1 || slices < 1) return m;
  sunSpaceBasis(towardsSun, m.u_, m.v_, m.w_);
  vec3 lo, hi;
  sunSpaceBounds(box, m.u_, m.v_, m.w_, lo, hi);
  m.n_ = resolution;
  m.k_ = slices;
  m.u0_ = lo.x;
  m.v0_ = lo.y;
  m.w0_ = lo.z;
  m.du_ = std::max(1e-6f, (hi.x - lo.x) / float(resolution));
  m.dv_ = std::max(1e-6f, (hi.y - lo.y) / float(resolution));
  m.dw_ = std::max(1e-6f, (hi.z - lo.z) / float(slices));
  m.tau_.assign(size_t(resolution) * size_t(resolution) * size_t(slices + 1), 0.0f);
  m.range_.assign(size_t(resolution) * size_t(resolution), vec2(0.0f));
  const float margin = 1e-3f * (hi.z - lo.z) + 1e-3f, length = (hi.z - lo.z) + 2.0f * margin;
  parallelFor(0, resolution, 1, [&](IndexRange rows) {
    std::vector<MediumSegment> segs;
    for (int j = rows.begin(); j != rows.end(); ++j)
      for (int i = 0; i < resolution; ++i) {
        const size_t texel = size_t(j) * size_t(resolution) + size_t(i);
        const float u = m.u0_ + (float(i) + 0.5f) * m.du_, v = m.v0_ + (float(j) + 0.5f) * m.dv_;
        const float start = m.w0_ - margin;  // w at t = 0
        const Ray ray{u * m.u_ + v * m.v_ + start * m.w_, m.w_};
        segs.clear();
        medium.segments(PixelRay{ray, -1, -1, true}, 0.0f, length, segs);
        if (segs.empty()) continue;
        // The slices span this texel's own depth range: thin layers keep their resolution.
        const float t0 = segs.front().tNear, t1 = segs.back().tFar;
        m.range_[texel] = vec2(start + t0, start + t1);
        float* out = &m.tau_[texel * size_t(slices + 1)];
        for (int k = 0; k <= slices; ++k) {
          const float t = t0 + (t1 - t0) * float(k) / float(slices);
          double tau = 0.0;
          for (const MediumSegment& sg : segs) {
            if (sg.tFar <= t && !(sg.tFar == sg.tNear && sg.tFar >= t)) continue;
            const double len = double(sg.tFar) - double(sg.tNear);
            const double part = len > 0.0 ? (double(sg.tFar) - std::max(double(t), double(sg.tNear))) / len : 1.0;
            tau += double(sg.opticalDepth) * std::clamp(part, 0.0, 1.0);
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
  const float w = glm::dot(p, w_);
  const float cu = std::clamp(fu, 0.0f, float(n_ - 1)), cv = std::clamp(fv, 0.0f, float(n_ - 1));
  const int i0 = std::min(int(cu), std::max(0, n_ - 2)), j0 = std::min(int(cv), std::max(0, n_ - 2));
  const int i1 = std::min(i0 + 1, n_ - 1), j1 = std::min(j0 + 1, n_ - 1);
  const float au = cu - float(i0), av = cv - float(j0);
  // Each texel's optical depth at p's depth, linear between its slices.
  auto at = [&](int i, int j) {
    const size_t texel = size_t(j) * size_t(n_) + size_t(i);
    const vec2 r = range_[texel];
    const float* tau = &tau_[texel * size_t(k_ + 1)];
    if (w <= r.x) return tau[0];
    if (w >= r.y) return 0.0f;
    const float fk = (w - r.x) / (r.y - r.x) * float(k_);
    const int k0 = std::min(int(fk), k_ - 1);
    const float ak = fk - float(k0);
    return (1.0f - ak) * tau[k0] + ak * tau[k0 + 1];
  };
  return (1.0f - av) * ((1.0f - au) * at(i0, j0) + au * at(i1, j0)) + av * ((1.0f - au) * at(i0, j1) + au * at(i1, j1));
}

}  // namespace nimbus
