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

// std::clamp(v, lo, hi) as it is written, v < lo ? lo : (hi < v ? hi : v),
// lane by lane: the same value for any v, NaN and signed zeros included
// (min(max(v, lo), hi) differs at v = -0 and NaN).
inline __m256 clampLikeStd(__m256 v, __m256 lo, __m256 hi) {
  const __m256 upper = _mm256_blendv_ps(v, hi, _mm256_cmp_ps(hi, v, _CMP_LT_OQ));
  return _mm256_blendv_ps(upper, lo, _mm256_cmp_ps(v, lo, _CMP_LT_OQ));
}

}  // namespace nimbus::simd
