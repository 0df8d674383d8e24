// Pre-integrated classification (Engel, Kraus, Ertl 2001; paper 001).
//
// For a ray segment of length d along which the data value goes linearly
// from s_f (front) to s_b (back), a table gives the segment's optical depth
// tau and its associated colour C (the light it emits towards its front end,
// attenuated inside the segment), i.e. a MediumSegment.
//
// Two ways to fill the table:
// - Fast (Eqs. 8-10 of 001, with the sign of Eq. 8 corrected):
//     tau = d / (s_b - s_f) * (T(s_b) - T(s_f)),   C = d / (s_b - s_f) * (K(s_b) - K(s_f))
//   with the integral functions T = int tau, K = int tau*c computed exactly in
//   double precision from the piecewise-linear TF. tau is exact for linear s;
//   C ignores self-attenuation (good when tau*d is small) and is clamped to
//   alpha * max colour. At s_f == s_b the limit tau(s) d, tau(s) c(s) d is used.
// - Exact: the segment is cut at the table's value nodes, each node interval
//   into `exactSubdivisions` pieces; each piece gets the exact mean extinction
//   and mean emission of its value interval and is integrated in closed form
//   with its own self-attenuation, front to back. tau is exact; C converges
//   with the subdivision (second order). Piece lengths depend only on |j - i|,
//   so the exponentials are computed once per diagonal: O(q N^2) exp and
//   O(q N^3 / 3) multiply-adds, about 1e3 times faster than the paper's 20 s.
//
// Units: values are data values; lengths are in the transfer function's unit
// distance (an actor converts metres to those). Tables are immutable after
// build (except update()) and safe to read from any thread.
#pragma once

#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/simd.h"
#include "nimbus/media/transfer_function.h"

namespace nimbus {

enum class PreintegrationMethod { Fast, Exact };

struct PreintegrationParams {
  int resolution = 256;  // value nodes per axis (N)
  double valueMin = 0.0;
  double valueMax = 1.0;
  PreintegrationMethod method = PreintegrationMethod::Exact;
  int exactSubdivisions = 4;  // pieces per node interval for the exact method (q)
};

struct PreintegratedSample {
  vec3 color{0.0f};          // associated colour C
  float opticalDepth = 0.0f; // tau; alpha = 1 - exp(-tau)
};

// Fixed length d: a (s_f, s_b) table.
class PreintegrationTable2D {
 public:
  static PreintegrationTable2D build(const TransferFunction& tf, const PreintegrationParams& params, double length);

  // After an edit that changed the TF only on [lo, hi] (data values; see
  // changedRange), recomputes the entries that can see the change. For the
  // exact method the result is bit-identical to a full rebuild; the fast
  // method rebuilds fully (it takes under a millisecond).
  void update(const TransferFunction& edited, double lo, double hi);
  // Entries recomputed by the last update() (for tests and --stats).
  size_t lastUpdatedEntries() const { return lastUpdated_; }
  // The largest k such that every entry (i, j) with i, j <= k is zero,
  // colour and optical depth (-1: entry (0, 0) is not). A lookup whose four
  // corners all lie there is zero: where the transfer function is clear
  // from the range's bottom up, a DVR kernel can skip it. Kept by update().
  int zeroCorner() const { return zeroCorner_; }

  // Bilinear lookup; values outside [valueMin, valueMax] are clamped.
  // Inline, in float: it runs once per ray step.
  PreintegratedSample lookup(float sf, float sb) const {
    const float maxIndex = float(n_ - 1);
    const float x = std::clamp((sf - minValueF_) * invStepF_, 0.0f, maxIndex);
    const float y = std::clamp((sb - minValueF_) * invStepF_, 0.0f, maxIndex);
    const int i0 = std::min(int(x), n_ - 2), j0 = std::min(int(y), n_ - 2);
    const float fx = x - float(i0), fy = y - float(j0);
    const PreintegratedSample* row0 = &entries_[size_t(i0) * size_t(n_) + size_t(j0)];
    const PreintegratedSample* row1 = row0 + n_;
    const float w00 = (1.0f - fx) * (1.0f - fy), w01 = (1.0f - fx) * fy, w10 = fx * (1.0f - fy), w11 = fx * fy;
    PreintegratedSample out;
    out.color = w00 * row0[0].color + w01 * row0[1].color + w10 * row1[0].color + w11 * row1[1].color;
    out.opticalDepth = w00 * row0[0].opticalDepth + w01 * row0[1].opticalDepth + w10 * row1[0].opticalDepth +
                       w11 * row1[1].opticalDepth;
    return out;
  }
  const PreintegratedSample& entry(int i, int j) const { return entries_[size_t(i) * size_t(n_) + size_t(j)]; }
  double nodeValue(int i) const { return params_.valueMin + i * step_; }
  int resolution() const { return n_; }
  double length() const { return length_; }
  const PreintegrationParams& params() const { return params_; }

 private:
  PreintegrationParams params_;
  int n_ = 0;
  double step_ = 0.0;
  double length_ = 0.0;
  double invStep_ = 0.0;
  float invStepF_ = 0.0f, minValueF_ = 0.0f;
  std::vector<PreintegratedSample> entries_;
  // Exact method: per fine piece, mean extinction and emission (kept for update()).
  std::vector<double> pieceSigma_;
  std::vector<dvec3> pieceEmission_;
  // Fast method: integral functions T and K at the nodes.
  std::vector<double> nodeT_;
  std::vector<dvec3> nodeK_;
  size_t lastUpdated_ = 0;
  int zeroCorner_ = -1;

  void computeIntegrals(const TransferFunction& tf, double lo, double hi, int& firstChanged, int& lastChanged);
  void computeEntries(const TransferFunction& tf, double lo, double hi, int firstChanged, int lastChanged);

  friend class PreintegrationTable3D;
};

// Length axis too: lengths 0 .. maxLength in `lengths` steps (entry 0 is the
// empty segment), as the projected-tetrahedra clouds need (004: 64x64x128).
class PreintegrationTable3D {
 public:
  static PreintegrationTable3D build(const TransferFunction& tf, const PreintegrationParams& params, int lengths,
                                     double maxLength);
  // Trilinear lookup; values are clamped to the table, lengths to [0, maxLength].
  // Inline, in float: it runs once per projected fragment. The optical depth
  // is interpolated as is (it is linear in the length, so exact along that
  // axis); the colour is interpolated as colour per unit opacity,
  // C / (1 - exp(-tau)), which varies slowly with the length (it is constant
  // for a TF of one colour), and multiplied back by the exact opacity: a
  // coarse length axis then costs little (linear interpolation of C itself
  // was 2x the error at 256 steps over the terrain's fog lengths).
  // slice() still gives the plain tables.
  // The optical depth of the segment, and its colour per unit opacity in
  // `perOpacity` (colour = perOpacity x (1 - exp(-tau))): for callers that
  // need exp(-tau) anyway (compositing) and so compute it once.
  float lookupPerOpacity(float sf, float sb, float length, vec3& perOpacity) const {
    const int L = int(slices_.size());
    const float maxIndex = float(n_ - 1);
    const float x = std::clamp((sf - minValueF_) * invStepF_, 0.0f, maxIndex);
    const float y = std::clamp((sb - minValueF_) * invStepF_, 0.0f, maxIndex);
    const float z = std::clamp(length * lengthScale_, 0.0f, float(L - 1));
    const int i0 = std::min(int(x), n_ - 2), j0 = std::min(int(y), n_ - 2), l0 = std::min(int(z), L - 2);
    const float fx = x - float(i0), fy = y - float(j0), fz = z - float(l0);
    const size_t stride = size_t(L);
    const PreintegratedSample* p00 = &interleaved_[(size_t(i0) * size_t(n_) + size_t(j0)) * stride + size_t(l0)];
    const PreintegratedSample* p01 = p00 + stride;
    const PreintegratedSample* p10 = p00 + size_t(n_) * stride;
    const PreintegratedSample* p11 = p10 + stride;
    const float w00 = (1.0f - fx) * (1.0f - fy), w01 = (1.0f - fx) * fy, w10 = fx * (1.0f - fy), w11 = fx * fy;
    const float a = 1.0f - fz, b = fz;
    // w00 (a p00[0] + b p00[1]) + w01 (...) + w10 (...) + w11 (...), left to
    // right, on colour and optical depth at once: an entry is 16 bytes
    // (r, g, b, tau), so one SSE lane per component does exactly the
    // scalar operations.
    static_assert(sizeof(PreintegratedSample) == 16);
    const __m128 va = _mm_set1_ps(a), vb = _mm_set1_ps(b);
    auto alongLength = [&](const PreintegratedSample* p) {
      return _mm_add_ps(_mm_mul_ps(va, _mm_loadu_ps(&p[0].color.r)), _mm_mul_ps(vb, _mm_loadu_ps(&p[1].color.r)));
    };
    __m128 sum = _mm_add_ps(_mm_mul_ps(_mm_set1_ps(w00), alongLength(p00)), _mm_mul_ps(_mm_set1_ps(w01), alongLength(p01)));
    sum = _mm_add_ps(sum, _mm_mul_ps(_mm_set1_ps(w10), alongLength(p10)));
    sum = _mm_add_ps(sum, _mm_mul_ps(_mm_set1_ps(w11), alongLength(p11)));
    alignas(16) float out[4];
    _mm_store_ps(out, sum);
    perOpacity = vec3(out[0], out[1], out[2]);
    return out[3];
  }
  // lookupPerOpacity for the 8 lanes of `sf`, `sb`, `length` whose bit is
  // set in `lanes`: the optical depths in `tau` and the colours per unit
  // opacity in `r`, `g`, `b` (0 in the other lanes, which may hold anything:
  // they are never looked up). The index arithmetic is 8-wide, the
  // interpolation one lane at a time; both are lookupPerOpacity's operations
  // in its order, so every lane gets exactly its bits.
  void lookupPerOpacity8(__m256 sf, __m256 sb, __m256 length, unsigned lanes, __m256& tau, __m256& r, __m256& g,
                         __m256& b) const {
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
    const auto clamp = simd::clampLikeStd;
    const int L = int(slices_.size());
    const __m256 maxIndex = _mm256_set1_ps(float(n_ - 1));
    const __m256 minValue = _mm256_set1_ps(minValueF_), invStep = _mm256_set1_ps(invStepF_);
    const __m256 x = clamp(_mm256_mul_ps(_mm256_sub_ps(sf, minValue), invStep), zero, maxIndex);
    const __m256 y = clamp(_mm256_mul_ps(_mm256_sub_ps(sb, minValue), invStep), zero, maxIndex);
    const __m256 z = clamp(_mm256_mul_ps(length, _mm256_set1_ps(lengthScale_)), zero, _mm256_set1_ps(float(L - 1)));
    const __m256i i0 = _mm256_min_epi32(_mm256_cvttps_epi32(x), _mm256_set1_epi32(n_ - 2));
    const __m256i j0 = _mm256_min_epi32(_mm256_cvttps_epi32(y), _mm256_set1_epi32(n_ - 2));
    const __m256i l0 = _mm256_min_epi32(_mm256_cvttps_epi32(z), _mm256_set1_epi32(L - 2));
    const __m256 fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(i0)), fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(j0));
    const __m256 fz = _mm256_sub_ps(z, _mm256_cvtepi32_ps(l0));
    const __m256 gx = _mm256_sub_ps(one, fx), gy = _mm256_sub_ps(one, fy);
    alignas(32) float w00[8], w01[8], w10[8], w11[8], wa[8], wb[8];
    alignas(32) int32_t base[8];
    _mm256_store_ps(w00, _mm256_mul_ps(gx, gy));
    _mm256_store_ps(w01, _mm256_mul_ps(gx, fy));
    _mm256_store_ps(w10, _mm256_mul_ps(fx, gy));
    _mm256_store_ps(w11, _mm256_mul_ps(fx, fy));
    _mm256_store_ps(wa, _mm256_sub_ps(one, fz));
    _mm256_store_ps(wb, fz);
    // (i0 n + j0) L + l0 entries; the table has at most 2^31 of them.
    const __m256i row = _mm256_add_epi32(_mm256_mullo_epi32(i0, _mm256_set1_epi32(n_)), j0);
    _mm256_store_si256(reinterpret_cast<__m256i*>(base),
                       _mm256_add_epi32(_mm256_mullo_epi32(row, _mm256_set1_epi32(L)), l0));
    const size_t stride = size_t(L), rowStride = size_t(n_) * stride;
    __m128 lane[8];
    for (int k = 0; k < 8; ++k) lane[k] = _mm_setzero_ps();
    for (unsigned m = lanes; m != 0; m &= m - 1) {
      const int k = __builtin_ctz(m);
      const PreintegratedSample* p00 = &interleaved_[size_t(uint32_t(base[k]))];
      const PreintegratedSample* p01 = p00 + stride;
      const PreintegratedSample* p10 = p00 + rowStride;
      const PreintegratedSample* p11 = p10 + stride;
      const __m128 va = _mm_set1_ps(wa[k]), vb = _mm_set1_ps(wb[k]);
      auto alongLength = [&](const PreintegratedSample* p) {
        return _mm_add_ps(_mm_mul_ps(va, _mm_loadu_ps(&p[0].color.r)), _mm_mul_ps(vb, _mm_loadu_ps(&p[1].color.r)));
      };
      __m128 sum =
          _mm_add_ps(_mm_mul_ps(_mm_set1_ps(w00[k]), alongLength(p00)), _mm_mul_ps(_mm_set1_ps(w01[k]), alongLength(p01)));
      sum = _mm_add_ps(sum, _mm_mul_ps(_mm_set1_ps(w10[k]), alongLength(p10)));
      lane[k] = _mm_add_ps(sum, _mm_mul_ps(_mm_set1_ps(w11[k]), alongLength(p11)));
    }
    // Lanes (r, g, b, tau) to components.
    _MM_TRANSPOSE4_PS(lane[0], lane[1], lane[2], lane[3]);
    _MM_TRANSPOSE4_PS(lane[4], lane[5], lane[6], lane[7]);
    r = _mm256_set_m128(lane[4], lane[0]);
    g = _mm256_set_m128(lane[5], lane[1]);
    b = _mm256_set_m128(lane[6], lane[2]);
    tau = _mm256_set_m128(lane[7], lane[3]);
  }
  PreintegratedSample lookup(float sf, float sb, float length) const {
    PreintegratedSample out;
    vec3 perOpacity;
    out.opticalDepth = lookupPerOpacity(sf, sb, length, perOpacity);
    out.color = perOpacity * -std::expm1(-out.opticalDepth);
    return out;
  }
  const PreintegrationTable2D& slice(int l) const { return slices_[size_t(l)]; }
  int lengths() const { return int(slices_.size()); }
  double maxLength() const { return maxLength_; }
  // Memory held (the slices and the interleaved copy the lookup reads).
  size_t bytes() const { return 2 * interleaved_.size() * sizeof(PreintegratedSample); }
  // The zero-opacity test of 004 section 4.1: true when no segment with values
  // inside [smin, smax] and any length up to maxLength has tau > 0.
  bool zeroOpacity(float smin, float smax) const;

 private:
  std::vector<PreintegrationTable2D> slices_;
  double maxLength_ = 0.0;
  std::vector<PreintegratedSample> interleaved_;  // [sf][sb][length], length fastest; colour per unit opacity
  int n_ = 0;
  float lengthScale_ = 0.0f, invStepF_ = 0.0f, minValueF_ = 0.0f;
};

// The smallest value interval outside which `a` and `b` agree (both TFs have
// the same extinction and colour); empty (lo > hi) when they are equal.
void changedRange(const TransferFunction& a, const TransferFunction& b, double& lo, double& hi);

// The same segment at length `to` instead of `from` (opacity correction):
// tau scales with length, C by (1 - e^-tau') / (1 - e^-tau), exact for s_f == s_b.
PreintegratedSample adjustLength(const PreintegratedSample& s, double from, double to);

}  // namespace nimbus
