// AVX2 helpers for the volume hot loops (private). Every lane computes the
// same IEEE operations as every other, so a value never depends on which
// lane or batch it was computed in: results stay independent of batching
// (and so of empty-space skipping and tiling).
#pragma once

#include <immintrin.h>

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "nimbus/media/preintegration.h"
#include "nimbus/volumes/compact_voxels.h"
#include "nimbus/volumes/gradients.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus::simd {

// exp(x) for x <= 0 (x >= -87.3: below that the result is flushed to 0):
// 2^n * p(r), r = x - n ln2 in [-ln2/2, ln2/2], p of degree 6 (relative
// error about 2e-7).
inline __m256 expNegative(__m256 x) {
  x = _mm256_max_ps(x, _mm256_set1_ps(-87.3f));
  const __m256 log2e = _mm256_set1_ps(1.44269504088896341f);
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, log2e), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693145751953125f), x);
  const __m256 r2 = _mm256_fnmadd_ps(n, _mm256_set1_ps(1.42860682030941723212e-6f), r);
  __m256 p = _mm256_set1_ps(1.0f / 720.0f);
  p = _mm256_fmadd_ps(p, r2, _mm256_set1_ps(1.0f / 120.0f));
  p = _mm256_fmadd_ps(p, r2, _mm256_set1_ps(1.0f / 24.0f));
  p = _mm256_fmadd_ps(p, r2, _mm256_set1_ps(1.0f / 6.0f));
  p = _mm256_fmadd_ps(p, r2, _mm256_set1_ps(0.5f));
  p = _mm256_fmadd_ps(p, r2, _mm256_set1_ps(1.0f));
  p = _mm256_fmadd_ps(p, r2, _mm256_set1_ps(1.0f));
  const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
}

// 1 - exp(-tau) for tau >= 0 (an opacity): 1 - expNegative(-tau), but
// from its series tau (1 - tau/2 + tau^2/6 - tau^3/24) below tau = 1/16,
// where the difference would cancel (the first term the series leaves out
// is below 1.3e-7 of it there: tau^4 / 120). Relative error measured over
// [0, 88]: 5.2e-7 (tests/volumes/test_gradients.cpp).
inline __m256 oneMinusExpNegative(__m256 tau) {
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 above = _mm256_sub_ps(one, expNegative(_mm256_sub_ps(_mm256_setzero_ps(), tau)));
  __m256 p = _mm256_fmadd_ps(tau, _mm256_set1_ps(-1.0f / 24.0f), _mm256_set1_ps(1.0f / 6.0f));
  p = _mm256_fmadd_ps(tau, p, _mm256_set1_ps(-0.5f));
  p = _mm256_fmadd_ps(tau, p, one);
  const __m256 series = _mm256_mul_ps(tau, p);
  return _mm256_blendv_ps(above, series, _mm256_cmp_ps(tau, _mm256_set1_ps(1.0f / 16.0f), _CMP_LT_OQ));
}

// The same for one value, with the 8-wide functions' bits (every lane
// computes the same operations): for scalar loops that must give the
// chunked kernels' images.
inline float expNegative(float x) { return _mm256_cvtss_f32(expNegative(_mm256_set1_ps(x))); }
inline float oneMinusExpNegative(float tau) { return _mm256_cvtss_f32(oneMinusExpNegative(_mm256_set1_ps(tau))); }

// 8 lanes' 32-bit words at bytes + base[k] + offset[r], row r: scalar
// loads into the lanes instead of AVX2 gathers. On this project's machines
// (AMD Zen 5) they reach up to 1.4x a gather's rate (the same rate in
// BM_LaneLoadCeiling), and the DVR and MIP kernels ran 4-5 % faster with
// them (issue 18). The words are the gather's, so the bits are too.
template <int kRows>
inline void loadRows(const uint8_t* bytes, __m256i base, const ptrdiff_t (&offset)[kRows], __m256i (&row)[kRows]) {
  alignas(32) int32_t at[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(at), base);
  auto word = [&](int lane, int r) {
    int32_t w;
    std::memcpy(&w, bytes + at[lane] + offset[r], 4);
    return w;
  };
  for (int r = 0; r < kRows; ++r) {
    __m128i lo = _mm_cvtsi32_si128(word(0, r)), hi = _mm_cvtsi32_si128(word(4, r));
    lo = _mm_insert_epi32(lo, word(1, r), 1), hi = _mm_insert_epi32(hi, word(5, r), 1);
    lo = _mm_insert_epi32(lo, word(2, r), 2), hi = _mm_insert_epi32(hi, word(6, r), 2);
    lo = _mm_insert_epi32(lo, word(3, r), 3), hi = _mm_insert_epi32(hi, word(7, r), 3);
    row[r] = _mm256_inserti128_si256(_mm256_castsi128_si256(lo), hi, 1);
  }
}

// 8 lanes' pairs of floats (a, b in the low half of p[lane]) as a vector
// of the a's and one of the b's.
inline void transposePairs(const __m128 (&p)[8], __m256& a, __m256& b) {
  const __m128 p01 = _mm_unpacklo_ps(p[0], p[1]), p23 = _mm_unpacklo_ps(p[2], p[3]);
  const __m128 p45 = _mm_unpacklo_ps(p[4], p[5]), p67 = _mm_unpacklo_ps(p[6], p[7]);
  a = _mm256_set_m128(_mm_movelh_ps(p45, p67), _mm_movelh_ps(p01, p23));
  b = _mm256_set_m128(_mm_movehl_ps(p67, p45), _mm_movehl_ps(p23, p01));
}

// The cells of 8 index-space points in a grid of `d` voxels, and the
// points' fractions in them, clamped like VolumeGrid::sample.
struct Cells8 {
  __m256i ix, iy, iz;
  __m256 fx, fy, fz;
};
inline Cells8 cells(const glm::ivec3& d, __m256 x, __m256 y, __m256 z) {
  const __m256 zero = _mm256_setzero_ps();
  x = _mm256_min_ps(_mm256_max_ps(x, zero), _mm256_set1_ps(float(d.x - 1)));
  y = _mm256_min_ps(_mm256_max_ps(y, zero), _mm256_set1_ps(float(d.y - 1)));
  z = _mm256_min_ps(_mm256_max_ps(z, zero), _mm256_set1_ps(float(d.z - 1)));
  Cells8 c;
  c.ix = _mm256_min_epi32(_mm256_cvttps_epi32(x), _mm256_set1_epi32(d.x - 2));
  c.iy = _mm256_min_epi32(_mm256_cvttps_epi32(y), _mm256_set1_epi32(d.y - 2));
  c.iz = _mm256_min_epi32(_mm256_cvttps_epi32(z), _mm256_set1_epi32(d.z - 2));
  c.fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(c.ix));
  c.fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(c.iy));
  c.fz = _mm256_sub_ps(z, _mm256_cvtepi32_ps(c.iz));
  return c;
}

// Trilinear samples of `grid` at 8 index-space points (x, y, z per lane),
// clamped like VolumeGrid::sample.
inline __m256 trilinear(const VolumeGrid& grid, __m256 x, __m256 y, __m256 z) {
  const glm::ivec3 d = grid.dims();
  const auto [ix, iy, iz, fx, fy, fz] = cells(d, x, y, z);
  const int sy = d.x, sz = d.x * d.y;  // the grid is below 2^31 voxels
  const __m256i base = _mm256_add_epi32(_mm256_add_epi32(ix, _mm256_mullo_epi32(iy, _mm256_set1_epi32(sy))),
                                        _mm256_mullo_epi32(iz, _mm256_set1_epi32(sz)));
  // Each corner row's two voxels (x and x + 1) by one 8-byte load a lane,
  // transposed into lanes.
  alignas(32) int32_t at[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(at), base);
  const float* v = grid.values().data();
  const ptrdiff_t row[4] = {0, sy, sz, ptrdiff_t(sz) + sy};
  __m256 pair[4][2];
  for (int r = 0; r < 4; ++r) {
    __m128 p[8];
    for (int l = 0; l < 8; ++l) p[l] = _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(v + ptrdiff_t(at[l]) + row[r]));
    transposePairs(p, pair[r][0], pair[r][1]);
  }
  const __m256 v000 = pair[0][0], v100 = pair[0][1], v010 = pair[1][0], v110 = pair[1][1];
  const __m256 v001 = pair[2][0], v101 = pair[2][1], v011 = pair[3][0], v111 = pair[3][1];
  // The same operations, in the same order, as VolumeGrid::sample (a + f (b - a)).
  auto lerp = [](__m256 a, __m256 b, __m256 f) { return _mm256_add_ps(a, _mm256_mul_ps(f, _mm256_sub_ps(b, a))); };
  const __m256 c00 = lerp(v000, v100, fx), c10 = lerp(v010, v110, fx);
  const __m256 c01 = lerp(v001, v101, fx), c11 = lerp(v011, v111, fx);
  const __m256 c0 = lerp(c00, c10, fy), c1 = lerp(c01, c11, fy);
  return lerp(c0, c1, fz);
}

// The same samples from a grid's compact copy (compact_voxels.h): one
// 32-bit gather per corner row holds a voxel and its +x neighbour, so 4
// gathers instead of 8; the values converted back are the grid's floats,
// and the arithmetic is trilinear()'s, so the bits are the same.
template <int kBytes>
inline __m256 trilinearCompact(const CompactVoxels& c, __m256 x, __m256 y, __m256 z) {
  const glm::ivec3 d = c.dims;
  const auto [ix, iy, iz, fx, fy, fz] = cells(d, x, y, z);
  const int sy = d.x * kBytes, sz = d.x * d.y * kBytes;  // byte strides (the copy is below 2^31 bytes)
  __m256i base = _mm256_add_epi32(_mm256_add_epi32(ix, _mm256_mullo_epi32(iy, _mm256_set1_epi32(d.x))),
                                  _mm256_mullo_epi32(iz, _mm256_set1_epi32(d.x * d.y)));
  if constexpr (kBytes == 2) base = _mm256_add_epi32(base, base);
  const __m256i mask = _mm256_set1_epi32(kBytes == 1 ? 0xff : 0xffff);
  const __m256 offset = _mm256_set1_ps(c.offset);
  __m256i g[4];
  loadRows(c.bytes.data(), base, {0, sy, sz, ptrdiff_t(sz) + sy}, g);
  // A row's two voxels (x and x + 1) as floats.
  auto row = [&](int r, __m256& a, __m256& b) {
    a = _mm256_add_ps(_mm256_cvtepi32_ps(_mm256_and_si256(g[r], mask)), offset);
    b = _mm256_add_ps(_mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(g[r], 8 * kBytes), mask)), offset);
  };
  __m256 v000, v100, v010, v110, v001, v101, v011, v111;
  row(0, v000, v100);
  row(1, v010, v110);
  row(2, v001, v101);
  row(3, v011, v111);
  auto lerp = [](__m256 a, __m256 b, __m256 f) { return _mm256_add_ps(a, _mm256_mul_ps(f, _mm256_sub_ps(b, a))); };
  const __m256 c00 = lerp(v000, v100, fx), c10 = lerp(v010, v110, fx);
  const __m256 c01 = lerp(v001, v101, fx), c11 = lerp(v011, v111, fx);
  const __m256 c0 = lerp(c00, c10, fy), c1 = lerp(c01, c11, fy);
  return lerp(c0, c1, fz);
}

// GradientVolume::sampleGradient at 8 index-space points: the same cells,
// the corners' vectors read a row's pair of voxels at a time and
// transposed into lanes (floats: a 16-byte load holds x0 y0 z0 x1, an
// 8-byte one y1 z1; packed: one 16-byte load holds x0 y0 z0 x1 y1 z1 as
// 16-bit integers, each converted and scaled as GradientVolume::at does),
// and glm::mix's operations (a (1 - t) + b t) in its order, so each lane
// has its bits.
inline void sampleGradients(const GradientVolume& gv, __m256 x, __m256 y, __m256 z, __m256 (&out)[3]) {
  static_assert(sizeof(vec3) == 3 * sizeof(float));
  const glm::ivec3 d = gv.dims;
  const auto [ix, iy, iz, fx, fy, fz] = cells(d, x, y, z);
  const __m256i base = _mm256_add_epi32(_mm256_add_epi32(ix, _mm256_mullo_epi32(iy, _mm256_set1_epi32(d.x))),
                                        _mm256_mullo_epi32(iz, _mm256_set1_epi32(d.x * d.y)));
  alignas(32) int32_t at[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(at), base);
  const ptrdiff_t sy = d.x, sz = ptrdiff_t(d.x) * d.y;  // voxel strides
  const ptrdiff_t row[4] = {0, sy, sz, sz + sy};          // the corner rows (y, z) = 00, 10, 01, 11
  __m256 corner[4][6];  // per row: x0 y0 z0 x1 y1 z1 (voxels i and i + 1) across the lanes
  if (!gv.packed.empty()) {
    const int16_t* g = gv.packed.data();
    const __m256 scale = _mm256_set1_ps(gv.packedScale);
    auto scaled = [&](__m128i c) { return _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_cvtepi16_epi32(c)), scale); };
    for (int r = 0; r < 4; ++r) {
      __m128i v[8];
      for (int l = 0; l < 8; ++l)
        v[l] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(g + 3 * (ptrdiff_t(at[l]) + row[r])));
      // An 8 x 8 transpose of 16-bit words, of which the first 6 rows are kept.
      const __m128i t0 = _mm_unpacklo_epi16(v[0], v[1]), t1 = _mm_unpackhi_epi16(v[0], v[1]);
      const __m128i t2 = _mm_unpacklo_epi16(v[2], v[3]), t3 = _mm_unpackhi_epi16(v[2], v[3]);
      const __m128i t4 = _mm_unpacklo_epi16(v[4], v[5]), t5 = _mm_unpackhi_epi16(v[4], v[5]);
      const __m128i t6 = _mm_unpacklo_epi16(v[6], v[7]), t7 = _mm_unpackhi_epi16(v[6], v[7]);
      const __m128i u0 = _mm_unpacklo_epi32(t0, t2), u1 = _mm_unpackhi_epi32(t0, t2), u2 = _mm_unpacklo_epi32(t1, t3);
      const __m128i u4 = _mm_unpacklo_epi32(t4, t6), u5 = _mm_unpackhi_epi32(t4, t6), u6 = _mm_unpacklo_epi32(t5, t7);
      corner[r][0] = scaled(_mm_unpacklo_epi64(u0, u4));
      corner[r][1] = scaled(_mm_unpackhi_epi64(u0, u4));
      corner[r][2] = scaled(_mm_unpacklo_epi64(u1, u5));
      corner[r][3] = scaled(_mm_unpackhi_epi64(u1, u5));
      corner[r][4] = scaled(_mm_unpacklo_epi64(u2, u6));
      corner[r][5] = scaled(_mm_unpackhi_epi64(u2, u6));
    }
  } else {
    const float* g = &gv.gradient.data()->x;
    for (int r = 0; r < 4; ++r) {
      __m128 a[8], b[8];
      for (int l = 0; l < 8; ++l) {
        const float* p = g + 3 * (ptrdiff_t(at[l]) + row[r]);
        a[l] = _mm_loadu_ps(p);                                                    // x0 y0 z0 x1
        b[l] = _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(p + 4));  // y1 z1
      }
      _MM_TRANSPOSE4_PS(a[0], a[1], a[2], a[3]);
      _MM_TRANSPOSE4_PS(a[4], a[5], a[6], a[7]);
      for (int k = 0; k < 4; ++k) corner[r][k] = _mm256_set_m128(a[4 + k], a[k]);
      transposePairs(b, corner[r][4], corner[r][5]);
    }
  }
  const __m256 one = _mm256_set1_ps(1.0f);
  auto mix = [&](__m256 a, __m256 b, __m256 t) { return _mm256_add_ps(_mm256_mul_ps(a, _mm256_sub_ps(one, t)), _mm256_mul_ps(b, t)); };
  for (int c = 0; c < 3; ++c) {
    const __m256 c00 = mix(corner[0][c], corner[0][3 + c], fx), c10 = mix(corner[1][c], corner[1][3 + c], fx);
    const __m256 c01 = mix(corner[2][c], corner[2][3 + c], fx), c11 = mix(corner[3][c], corner[3][3 + c], fx);
    out[c] = mix(mix(c00, c10, fy), mix(c01, c11, fy), fz);
  }
}

}  // namespace nimbus::simd
