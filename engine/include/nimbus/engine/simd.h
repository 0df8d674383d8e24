// 8-wide helpers for hot loops that must keep the scalar code's bits
// (images stay the same when a loop is vectorised).
//
// exp(x) for 8 floats at once with exactly the bits of the C library's
// std::exp(float) (glibc 2.36's expf as it runs on an x86-64-v3 machine, the
// build's target), so a hot loop can take its exponentials 8 at a time and
// still give the same images as the scalar code it replaces.
//
// The algorithm is the one glibc's expf uses (Szabolcs Nagy's, from Arm's
// optimized-routines), in double precision:
//   z = x 32 / ln 2 = k + r, k the nearest integer, |r| <= 1/2;
//   exp(x) = 2^(k/32) 2^(r/32) ~= s (C0 r^3 + C1 r^2 + C2 r + 1),
//   s = 2^(k/32) from a 32-entry table of 2^(i/32) and k's high bits put
//   straight into the exponent field;
// then rounded once to float. The multiply-adds are fused where glibc's FMA
// build fuses them (r = z - k included), which is what makes the bits equal.
// tests/unit/test_math.cpp checks the equality on floats across the whole
// range used (-87 <= x <= 0); a full sweep of every float there
// (1.1e9 of them) found no difference.
#pragma once

#include <immintrin.h>

#include <cmath>
#include <cstdint>

namespace nimbus::simd {

// 2^(i/32) to the nearest double, less i << 47 (so that adding k << 47 to
// entry k mod 32 gives 2^(k/32) for any integer k in range).
alignas(64) inline constexpr uint64_t kExp2Steps[32] = {
    0x3ff0000000000000ull, 0x3fefd9b0d3158574ull, 0x3fefb5586cf9890full, 0x3fef9301d0125b51ull,
    0x3fef72b83c7d517bull, 0x3fef54873168b9aaull, 0x3fef387a6e756238ull, 0x3fef1e9df51fdee1ull,
    0x3fef06fe0a31b715ull, 0x3feef1a7373aa9cbull, 0x3feedea64c123422ull, 0x3feece086061892dull,
    0x3feebfdad5362a27ull, 0x3feeb42b569d4f82ull, 0x3feeab07dd485429ull, 0x3feea47eb03a5585ull,
    0x3feea09e667f3bcdull, 0x3fee9f75e8ec5f74ull, 0x3feea11473eb0187ull, 0x3feea589994cce13ull,
    0x3feeace5422aa0dbull, 0x3feeb737b0cdc5e5ull, 0x3feec49182a3f090ull, 0x3feed503b23e255dull,
    0x3feee89f995ad3adull, 0x3feeff76f2fb5e47ull, 0x3fef199bdd85529cull, 0x3fef3720dcef9069ull,
    0x3fef5818dcfba487ull, 0x3fef7c97337b9b5full, 0x3fefa4afa2a490daull, 0x3fefd0765b6e4540ull,
};

// exp of 4 floats in [-87, 0], computed as 4 doubles.
inline __m128 expNegative4(__m128 x) {
  const __m256d xd = _mm256_cvtps_pd(x);
  const __m256d invLn2N = _mm256_set1_pd(0x1.71547652b82fep+0 * 32);
  const __m256d shift = _mm256_set1_pd(0x1.8p+52);  // adding it rounds to an integer in the low bits
  __m256d kd = _mm256_add_pd(_mm256_mul_pd(invLn2N, xd), shift);
  const __m256i ki = _mm256_castpd_si256(kd);
  kd = _mm256_sub_pd(kd, shift);
  const __m256d r = _mm256_fmsub_pd(invLn2N, xd, kd);
  const __m256i entry = _mm256_i64gather_epi64(reinterpret_cast<const long long*>(kExp2Steps),
                                               _mm256_and_si256(ki, _mm256_set1_epi64x(31)), 8);
  const __m256d s = _mm256_castsi256_pd(_mm256_add_epi64(entry, _mm256_slli_epi64(ki, 47)));
  const __m256d c0 = _mm256_set1_pd(0x1.c6af84b912394p-5 / 32 / 32 / 32);
  const __m256d c1 = _mm256_set1_pd(0x1.ebfce50fac4f3p-3 / 32 / 32);
  const __m256d c2 = _mm256_set1_pd(0x1.62e42ff0c52d6p-1 / 32);
  const __m256d z = _mm256_fmadd_pd(c0, r, c1);
  const __m256d r2 = _mm256_mul_pd(r, r);
  __m256d y = _mm256_fmadd_pd(c2, r, _mm256_set1_pd(1.0));
  y = _mm256_fmadd_pd(z, r2, y);
  return _mm256_cvtpd_ps(_mm256_mul_pd(y, s));
}

// y with the lanes of `outside` (a lane mask) replaced by f(x) lane by
// lane: the library's answer where an 8-wide function does not cover x.
template <class F>
inline __m256 byLibrary(__m256 x, __m256 y, unsigned outside, F f) {
  if (outside == 0) return y;
  alignas(32) float xs[8], ys[8];
  _mm256_store_ps(xs, x);
  _mm256_store_ps(ys, y);
  for (unsigned m = outside; m != 0; m &= m - 1) {
    const int k = __builtin_ctz(m);
    ys[k] = f(xs[k]);
  }
  return _mm256_load_ps(ys);
}

// std::exp of 8 floats, bit for bit. Lanes in [-87, 0] are computed 8-wide;
// any other lane (rare where this is used: optical depths above 87, NaN)
// is handed to std::exp.
inline __m256 expExact8(__m256 x) {
  const __m256 y = _mm256_set_m128(expNegative4(_mm256_extractf128_ps(x, 1)), expNegative4(_mm256_castps256_ps128(x)));
  const __m256 inside = _mm256_and_ps(_mm256_cmp_ps(x, _mm256_set1_ps(-87.0f), _CMP_GE_OQ),
                                      _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_LE_OQ));
  return byLibrary(x, y, ~unsigned(_mm256_movemask_ps(inside)) & 0xffu, [](float v) { return std::exp(v); });
}

// std::expm1 of 8 floats, bit for bit, for x <= 0 (what 1 - exp(-tau)
// needs: an opacity). glibc 2.36's expm1f is fdlibm's (Sun, 1993), in float
// arithmetic without fused multiply-adds; this is its code for x <= 0 with
// the branches taken lane by lane:
//   |x| < 2^-25: x;  |x| >= 27 ln 2: -1;
//   else x = k ln 2 + r, k = 0 for |x| <= ln 2 / 2, -1 below 3 ln 2 / 2, else
//   trunc(x / ln 2 - 1/2), r as hi - lo with its correction c; then fdlibm's
//   rational approximation of r, and the result rebuilt for k = 0, -1 or <= -2.
// Any other lane (positive, NaN) is handed to std::expm1. tests/unit/
// test_math.cpp checks it against the library on floats across [-88, 0].
inline __m256 expm1Exact8(__m256 x) {
  const __m256 one = _mm256_set1_ps(1.0f), half = _mm256_set1_ps(0.5f), zero = _mm256_setzero_ps();
  const __m256i hx = _mm256_and_si256(_mm256_castps_si256(x), _mm256_set1_epi32(0x7fffffff));  // |x|'s bits
  auto above = [&](uint32_t bits) { return _mm256_castsi256_ps(_mm256_cmpgt_epi32(hx, _mm256_set1_epi32(int32_t(bits)))); };
  const __m256 large = above(0x4195b843u);   // |x| >= 27 ln 2
  const __m256 reduce = above(0x3eb17218u);  // |x| > ln 2 / 2
  const __m256 beyond = above(0x3f851591u);  // |x| >= 3 ln 2 / 2
  const __m256 tiny = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_set1_epi32(0x33000000), hx));  // |x| < 2^-25
  const __m256 ln2Hi = _mm256_set1_ps(6.9313812256e-01f), ln2Lo = _mm256_set1_ps(9.0580006145e-06f);
  // k: trunc(x / ln 2 - 1/2) (invln2 x + (-0.5), truncated), -1 or 0.
  const __m256i kGeneral = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(1.4426950216e+00f), x), _mm256_set1_ps(-0.5f)));
  const __m256i k = _mm256_castps_si256(_mm256_blendv_ps(
      _mm256_and_ps(reduce, _mm256_castsi256_ps(_mm256_set1_epi32(-1))), _mm256_castsi256_ps(kGeneral), beyond));
  const __m256 t = _mm256_cvtepi32_ps(k);
  // hi = x - t ln2_hi (t ln2_hi exact), lo = t ln2_lo; r = hi - lo, c = (hi - r) - lo.
  // For k = -1 this is fdlibm's x + ln2_hi and -ln2_lo; for k = 0, x and 0.
  const __m256 hi = _mm256_sub_ps(x, _mm256_mul_ps(t, ln2Hi)), lo = _mm256_mul_ps(t, ln2Lo);
  const __m256 r = _mm256_blendv_ps(x, _mm256_sub_ps(hi, lo), reduce);
  const __m256 c = _mm256_blendv_ps(zero, _mm256_sub_ps(_mm256_sub_ps(hi, r), lo), reduce);
  const __m256 hfx = _mm256_mul_ps(half, r), hxs = _mm256_mul_ps(r, hfx);
  __m256 q = _mm256_mul_ps(hxs, _mm256_set1_ps(-2.0109921195e-07f));
  q = _mm256_mul_ps(hxs, _mm256_add_ps(_mm256_set1_ps(4.0082177293e-06f), q));
  q = _mm256_mul_ps(hxs, _mm256_add_ps(_mm256_set1_ps(-7.9365076090e-05f), q));
  q = _mm256_mul_ps(hxs, _mm256_add_ps(_mm256_set1_ps(1.5873016091e-03f), q));
  q = _mm256_mul_ps(hxs, _mm256_add_ps(_mm256_set1_ps(-3.3333335072e-02f), q));
  const __m256 r1 = _mm256_add_ps(one, q);
  const __m256 t3 = _mm256_sub_ps(_mm256_set1_ps(3.0f), _mm256_mul_ps(r1, hfx));
  __m256 e = _mm256_mul_ps(hxs, _mm256_div_ps(_mm256_sub_ps(r1, t3), _mm256_sub_ps(_mm256_set1_ps(6.0f), _mm256_mul_ps(r, t3))));
  // k = 0: r - (r e - hxs).
  const __m256 y0 = _mm256_sub_ps(r, _mm256_sub_ps(_mm256_mul_ps(r, e), hxs));
  // k != 0: e = (r (e - c) - c) - hxs; k = -1: (r - e) / 2 - 1/2; k <= -2: (1 - (e - r)) 2^k - 1.
  e = _mm256_sub_ps(_mm256_sub_ps(_mm256_mul_ps(r, _mm256_sub_ps(e, c)), c), hxs);
  const __m256 yMinus1 = _mm256_sub_ps(_mm256_mul_ps(half, _mm256_sub_ps(r, e)), half);
  const __m256 scaled = _mm256_sub_ps(one, _mm256_sub_ps(e, r));
  const __m256 yk = _mm256_sub_ps(
      _mm256_castsi256_ps(_mm256_add_epi32(_mm256_castps_si256(scaled), _mm256_slli_epi32(k, 23))), one);
  __m256 y = _mm256_blendv_ps(yk, yMinus1, _mm256_castsi256_ps(_mm256_cmpeq_epi32(k, _mm256_set1_epi32(-1))));
  y = _mm256_blendv_ps(y0, y, reduce);
  y = _mm256_blendv_ps(y, x, tiny);
  y = _mm256_blendv_ps(y, _mm256_set1_ps(-1.0f), large);
  // Lanes this does not cover: above 0, NaN (-inf is -1, as the library's).
  const unsigned outside = unsigned(_mm256_movemask_ps(_mm256_cmp_ps(x, zero, _CMP_NLE_UQ))) & 0xffu;
  return byLibrary(x, y, outside, [](float v) { return std::expm1(v); });
}

// std::clamp(v, lo, hi) as it is written, v < lo ? lo : (hi < v ? hi : v),
// lane by lane: the same value for any v, NaN and signed zeros included
// (min(max(v, lo), hi) differs at v = -0 and NaN).
inline __m256 clampLikeStd(__m256 v, __m256 lo, __m256 hi) {
  const __m256 upper = _mm256_blendv_ps(v, hi, _mm256_cmp_ps(hi, v, _CMP_LT_OQ));
  return _mm256_blendv_ps(upper, lo, _mm256_cmp_ps(v, lo, _CMP_LT_OQ));
}

}  // namespace nimbus::simd
