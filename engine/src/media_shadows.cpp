#include "nimbus/engine/media_shadows.h"

#include "nimbus/engine/parallel.h"
#include "nimbus/engine/simd.h"
#include "sun_space_simd.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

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

void SunShadowMap::opticalDepth8(const float x[8], const float y[8], const float z[8], float out[8]) const {
  const __m256 zero = _mm256_setzero_ps();
  if (n_ == 0) {
    _mm256_storeu_ps(out, zero);
    return;
  }
  if (tau_.size() > size_t(INT32_MAX)) {  // beyond 32-bit gather indices: one lane at a time
    for (int l = 0; l < 8; ++l) out[l] = opticalDepth(vec3(x[l], y[l], z[l]));
    return;
  }
  // opticalDepth's expressions, lane by lane.
  const __m256 px = _mm256_loadu_ps(x), py = _mm256_loadu_ps(y), pz = _mm256_loadu_ps(z);
  simd::SunSpaceCell8 cell;
  if (!simd::sunSpaceCell8(px, py, pz, u_, v_, u0_, v0_, du_, dv_, n_, cell)) {
    _mm256_storeu_ps(out, zero);
    return;
  }
  const __m256 inside = cell.on, one = _mm256_set1_ps(1.0f);
  const __m256 w = simd::dot8(px, py, pz, w_);
  const __m256i oneI = _mm256_set1_epi32(1);
  const __m256i n = _mm256_set1_epi32(n_), stride = _mm256_set1_epi32(k_ + 1), kLast = _mm256_set1_epi32(k_ - 1);
  const __m256 slices = _mm256_set1_ps(float(k_));
  const float* range = &range_[0].x;
  const float* tau = tau_.data();
  auto at = [&](__m256i i, __m256i j) {
    const __m256i texel = _mm256_add_epi32(_mm256_mullo_epi32(j, n), i);
    const __m256i r2 = _mm256_slli_epi32(texel, 1);
    const __m256 rx = _mm256_i32gather_ps(range, r2, 4), ry = _mm256_i32gather_ps(range, _mm256_add_epi32(r2, oneI), 4);
    const __m256i base = _mm256_mullo_epi32(texel, stride);
    const __m256 below = _mm256_cmp_ps(w, rx, _CMP_LE_OQ);                                          // tau[0]
    const __m256 above = _mm256_andnot_ps(below, _mm256_cmp_ps(w, ry, _CMP_GE_OQ));                 // 0
    const __m256 between = _mm256_andnot_ps(_mm256_or_ps(below, above), inside);
    const __m256 fk = _mm256_mul_ps(_mm256_div_ps(_mm256_sub_ps(w, rx), _mm256_sub_ps(ry, rx)), slices);
    // Lanes not between take slice 0 (their fk may be anything).
    const __m256i k0 = _mm256_and_si256(_mm256_min_epi32(_mm256_cvttps_epi32(fk), kLast), _mm256_castps_si256(between));
    const __m256 ak = _mm256_sub_ps(fk, _mm256_cvtepi32_ps(k0));
    const __m256i at0 = _mm256_add_epi32(base, k0);
    const __m256 t0 = _mm256_i32gather_ps(tau, at0, 4), t1 = _mm256_i32gather_ps(tau, _mm256_add_epi32(at0, oneI), 4);
    const __m256 linear = _mm256_add_ps(_mm256_mul_ps(_mm256_sub_ps(one, ak), t0), _mm256_mul_ps(ak, t1));
    // below: tau[0] (k0 is 0 there, so t0); above: 0; between: linear.
    return _mm256_blendv_ps(_mm256_blendv_ps(zero, linear, between), t0, below);
  };
  const __m256 au = cell.au, av = cell.av, gu = _mm256_sub_ps(one, au), gv = _mm256_sub_ps(one, av);
  const __m256 near = _mm256_add_ps(_mm256_mul_ps(gu, at(cell.i0, cell.j0)), _mm256_mul_ps(au, at(cell.i1, cell.j0)));
  const __m256 far = _mm256_add_ps(_mm256_mul_ps(gu, at(cell.i0, cell.j1)), _mm256_mul_ps(au, at(cell.i1, cell.j1)));
  const __m256 result = _mm256_add_ps(_mm256_mul_ps(gv, near), _mm256_mul_ps(av, far));
  _mm256_storeu_ps(out, _mm256_and_ps(result, inside));
}

}  // namespace nimbus
