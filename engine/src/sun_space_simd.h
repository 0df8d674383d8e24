// The 8-wide lookup the renderer's two sun-space maps share
// (SunShadowMap::opticalDepth8 for media shadows, SurfaceShadowMap::
// visibility8 for light shafts): each lane's map coordinates and bilinear
// cell, with the operations of the maps' one-point lookups (glm::dot's
// order, std::clamp as written; the build does not contract a * b + c), so
// that every lane keeps their bits.
#pragma once

#include <immintrin.h>

#include <algorithm>

#include "nimbus/engine/math.h"
#include "nimbus/engine/simd.h"

namespace nimbus::simd {

// glm::dot(p, a) of 8 points: (x a.x + y a.y) + z a.z.
inline __m256 dot8(__m256 px, __m256 py, __m256 pz, const vec3& a) {
  return _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(px, _mm256_set1_ps(a.x)), _mm256_mul_ps(py, _mm256_set1_ps(a.y))),
                       _mm256_mul_ps(pz, _mm256_set1_ps(a.z)));
}

// A map of n x n texels over u in [u0, u0 + n du] and v likewise, texel
// centres at (i + 1/2) du.
struct SunSpaceCell8 {
  __m256 fu, fv;           // (dot(p, u) - u0) / du - 1/2, the same in v
  __m256 on;               // the lanes on the map: -1/2 <= fu, fv <= n - 1/2
  __m256i i0, j0, i1, j1;  // the cell's texels (texel 0 in lanes off the map)
  __m256 au, av;           // the weights of i1 and j1
};

// False when no lane is on the map (then only fu, fv and on are set).
inline bool sunSpaceCell8(__m256 px, __m256 py, __m256 pz, const vec3& u, const vec3& v, float u0, float v0, float du,
                          float dv, int n, SunSpaceCell8& c) {
  const __m256 half = _mm256_set1_ps(0.5f);
  c.fu = _mm256_sub_ps(_mm256_div_ps(_mm256_sub_ps(dot8(px, py, pz, u), _mm256_set1_ps(u0)), _mm256_set1_ps(du)), half);
  c.fv = _mm256_sub_ps(_mm256_div_ps(_mm256_sub_ps(dot8(px, py, pz, v), _mm256_set1_ps(v0)), _mm256_set1_ps(dv)), half);
  const __m256 lo = _mm256_set1_ps(-0.5f), hi = _mm256_set1_ps(float(n) - 0.5f);
  c.on = _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(c.fu, lo, _CMP_GE_OQ), _mm256_cmp_ps(c.fu, hi, _CMP_LE_OQ)),
                       _mm256_and_ps(_mm256_cmp_ps(c.fv, lo, _CMP_GE_OQ), _mm256_cmp_ps(c.fv, hi, _CMP_LE_OQ)));
  if (_mm256_testz_ps(c.on, c.on)) return false;
  const __m256 zero = _mm256_setzero_ps(), last = _mm256_set1_ps(float(n - 1));
  const __m256 cu = clampLikeStd(c.fu, zero, last), cv = clampLikeStd(c.fv, zero, last);
  const __m256i on = _mm256_castps_si256(c.on);
  const __m256i lastCell = _mm256_set1_epi32(std::max(0, n - 2)), lastTexel = _mm256_set1_epi32(n - 1);
  const __m256i one = _mm256_set1_epi32(1);
  c.i0 = _mm256_and_si256(_mm256_min_epi32(_mm256_cvttps_epi32(cu), lastCell), on);
  c.j0 = _mm256_and_si256(_mm256_min_epi32(_mm256_cvttps_epi32(cv), lastCell), on);
  c.i1 = _mm256_min_epi32(_mm256_add_epi32(c.i0, one), lastTexel);
  c.j1 = _mm256_min_epi32(_mm256_add_epi32(c.j0, one), lastTexel);
  c.au = _mm256_sub_ps(cu, _mm256_cvtepi32_ps(c.i0));
  c.av = _mm256_sub_ps(cv, _mm256_cvtepi32_ps(c.j0));
  return true;
}

}  // namespace nimbus::simd
