#include "nimbus/media/preintegration.h"

#include <algorithm>

#include "nimbus/engine/check.h"
#include "nimbus/engine/medium.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

PreintegratedSample homogeneous(double sigma, const dvec3& emission, double length) {
  const double tau = sigma * length;
  return PreintegratedSample{vec3(emission * (length * oneMinusExpOverX(tau))), float(tau)};
}

}  // namespace

PreintegrationTable2D PreintegrationTable2D::build(const TransferFunction& tf, const PreintegrationParams& params,
                                                   double length) {
  NIMBUS_CHECK_GE(params.resolution, 2);
  NIMBUS_CHECK_GE(params.exactSubdivisions, 1);
  NIMBUS_CHECK(length >= 0.0 && std::isfinite(length));
  PreintegrationTable2D t;
  t.params_ = params;
  if (!(t.params_.valueMax > t.params_.valueMin)) t.params_.valueMax = t.params_.valueMin + 1.0;
  t.n_ = params.resolution;
  t.step_ = (t.params_.valueMax - t.params_.valueMin) / double(t.n_ - 1);
  t.invStep_ = 1.0 / t.step_;
  t.invStepF_ = float(t.invStep_);
  t.minValueF_ = float(t.params_.valueMin);
  t.length_ = length;
  t.entries_.assign(size_t(t.n_) * size_t(t.n_), PreintegratedSample{});
  if (params.method == PreintegrationMethod::Exact) {
    const int q = params.exactSubdivisions;
    const size_t pieces = size_t(q) * size_t(t.n_ - 1);
    t.pieceSigma_.resize(pieces);
    t.pieceEmission_.resize(pieces);
  }
  t.update(tf, -INFINITY, INFINITY);
  return t;
}

void PreintegrationTable2D::update(const TransferFunction& tf, double lo, double hi) {
  int firstChanged = 0, lastChanged = -1;
  computeIntegrals(tf, lo, hi, firstChanged, lastChanged);
  computeEntries(tf, lo, hi, firstChanged, lastChanged);
  // zeroCorner(): the square at (0, 0) grown while its new row and column stay zero.
  auto zero = [&](int i, int j) {
    const PreintegratedSample& e = entry(i, j);
    return e.opticalDepth == 0.0f && e.color.r == 0.0f && e.color.g == 0.0f && e.color.b == 0.0f;
  };
  zeroCorner_ = -1;
  for (int k = 0; k < n_; ++k) {
    bool square = zero(k, k);
    for (int i = 0; i < k && square; ++i) square = zero(i, k) && zero(k, i);
    if (!square) break;
    zeroCorner_ = k;
  }
}

void PreintegrationTable2D::computeIntegrals(const TransferFunction& tf, double lo, double hi, int& firstChanged,
                                             int& lastChanged) {
  const int n = n_;
  if (params_.method == PreintegrationMethod::Fast) {
    // Integral functions at the nodes, in double. T and K are exact for the
    // piecewise-linear TF, so tau is exact for linear s (Eq. 8).
    nodeT_.assign(size_t(n), 0.0);
    nodeK_.assign(size_t(n), dvec3(0.0));
    for (int i = 0; i + 1 < n; ++i) {
      nodeT_[size_t(i) + 1] = nodeT_[size_t(i)] + tf.integrateExtinction(nodeValue(i), nodeValue(i + 1));
      nodeK_[size_t(i) + 1] = nodeK_[size_t(i)] + tf.integrateEmission(nodeValue(i), nodeValue(i + 1));
    }
    firstChanged = 0;
    lastChanged = n - 2;
    return;
  }
  // Exact: mean extinction and emission of every fine piece of the value axis.
  const int q = params_.exactSubdivisions;
  const int pieces = q * (n - 1);
  const double h = step_ / double(q);
  firstChanged = pieces;
  lastChanged = -1;
  for (int k = 0; k < pieces; ++k) {
    const double a = params_.valueMin + double(k) * h;
    const double b = k + 1 == pieces ? params_.valueMax : params_.valueMin + double(k + 1) * h;
    if (b < lo || a > hi) continue;
    pieceSigma_[size_t(k)] = tf.integrateExtinction(a, b) / (b - a);
    pieceEmission_[size_t(k)] = tf.integrateEmission(a, b) / (b - a);
    firstChanged = std::min(firstChanged, k);
    lastChanged = std::max(lastChanged, k);
  }
}

void PreintegrationTable2D::computeEntries(const TransferFunction& tf, double lo, double hi, int firstChanged,
                                           int lastChanged) {
  const int n = n_;
  const double d = length_;
  const vec3 cmax = tf.maxColor();
  lastUpdated_ = 0;
  // Diagonal entries: the limit s_f == s_b, a homogeneous segment; in the
  // fast method without self-attenuation, like its neighbours (Eqs. 9-10).
  for (int i = 0; i < n; ++i) {
    const double s = nodeValue(i);
    if (s < lo || s > hi) continue;
    const double tau = tf.extinction(s);
    PreintegratedSample& e = entries_[size_t(i) * size_t(n) + size_t(i)];
    if (params_.method == PreintegrationMethod::Fast) {
      const dvec3 c = glm::min(tau * d * dvec3(tf.color(s)), -std::expm1(-tau * d) * dvec3(cmax));
      e = PreintegratedSample{vec3(c), float(tau * d)};
    } else {
      e = homogeneous(tau, tau * dvec3(tf.color(s)), d);
    }
    ++lastUpdated_;
  }

  if (params_.method == PreintegrationMethod::Fast) {
    const std::vector<double>& T = nodeT_;
    const std::vector<dvec3>& K = nodeK_;
    parallelFor(0, n, 16, [&](IndexRange r) {
      for (int i = r.begin(); i != r.end(); ++i) {
        for (int j = 0; j < n; ++j) {
          if (i == j) continue;
          const double ds = nodeValue(j) - nodeValue(i);
          const double tau = d * (T[size_t(j)] - T[size_t(i)]) / ds;  // Eq. 8 (sign corrected): >= 0
          dvec3 c = d * (K[size_t(j)] - K[size_t(i)]) / ds;           // Eqs. 9-10
          // Without self-attenuation C can exceed what the slab can emit.
          c = glm::min(c, -std::expm1(-tau) * dvec3(cmax));
          entries_[size_t(i) * size_t(n) + size_t(j)] =
              PreintegratedSample{vec3(glm::max(c, dvec3(0.0))), float(std::max(tau, 0.0))};
        }
      }
    });
    lastUpdated_ = size_t(n) * size_t(n);
    return;
  }

  if (lastChanged < 0) return;
  const int q = params_.exactSubdivisions;
  const int pieces = q * (n - 1);
  // Entries (i, j), |j - i| = m, cross q*m pieces of length d / (q*m): the
  // exponentials depend on m only, so compute them once per diagonal.
  std::vector<size_t> updatedPerDiagonal(size_t(n), 0);
  parallelFor(1, n, 1, [&](IndexRange r) {
    std::vector<double> trans(static_cast<size_t>(pieces), 0.0), depth(static_cast<size_t>(pieces), 0.0);
    std::vector<dvec3> emitted(static_cast<size_t>(pieces), dvec3(0.0));
    for (int m = r.begin(); m != r.end(); ++m) {
      // Entries of this diagonal that see a changed piece: pieces q*i .. q*(i+m)-1.
      const int iFirst = std::max(0, (firstChanged - q * m) / q);
      const int iLast = std::min(n - 1 - m, lastChanged / q);
      if (iFirst > iLast) continue;
      const double len = d / double(q * m);
      const int kFirst = q * iFirst, kLast = q * (iLast + m) - 1;
      for (int k = kFirst; k <= kLast; ++k) {
        const double tau = pieceSigma_[size_t(k)] * len;
        depth[size_t(k)] = tau;
        trans[size_t(k)] = std::exp(-tau);
        emitted[size_t(k)] = pieceEmission_[size_t(k)] * (len * oneMinusExpOverX(tau));
      }
      for (int i = iFirst; i <= iLast; ++i) {
        const int j = i + m;
        const int k0 = q * i, k1 = q * j;  // pieces [k0, k1)
        if (k1 - 1 < firstChanged || k0 > lastChanged) continue;
        // Front to back from s_i to s_j ...
        double T = 1.0, tau = 0.0;
        dvec3 c(0.0);
        for (int k = k0; k < k1; ++k) {
          c += T * emitted[size_t(k)];
          T *= trans[size_t(k)];
          tau += depth[size_t(k)];
        }
        entries_[size_t(i) * size_t(n) + size_t(j)] = PreintegratedSample{vec3(c), float(tau)};
        // ... and from s_j back to s_i: same optical depth, other colour.
        T = 1.0;
        c = dvec3(0.0);
        for (int k = k1 - 1; k >= k0; --k) {
          c += T * emitted[size_t(k)];
          T *= trans[size_t(k)];
        }
        entries_[size_t(j) * size_t(n) + size_t(i)] = PreintegratedSample{vec3(c), float(tau)};
        updatedPerDiagonal[size_t(m)] += 2;
      }
    }
  });
  for (size_t u : updatedPerDiagonal) lastUpdated_ += u;
}

PreintegrationTable3D PreintegrationTable3D::build(const TransferFunction& tf, const PreintegrationParams& params,
                                                   int lengths, double maxLength) {
  NIMBUS_CHECK_GE(lengths, 2);
  NIMBUS_CHECK(maxLength > 0.0);
  PreintegrationTable3D t;
  t.maxLength_ = maxLength;
  // The value-axis integrals do not depend on the length: compute them once.
  const PreintegrationTable2D first = PreintegrationTable2D::build(tf, params, maxLength);
  t.slices_.assign(size_t(lengths), first);
  const int pieces =
      params.method == PreintegrationMethod::Exact ? params.exactSubdivisions * (first.n_ - 1) : first.n_ - 1;
  parallelFor(0, lengths - 1, 1, [&](IndexRange r) {
    for (int l = r.begin(); l != r.end(); ++l) {
      PreintegrationTable2D& slice = t.slices_[size_t(l)];
      slice.length_ = maxLength * double(l) / double(lengths - 1);
      slice.computeEntries(tf, -INFINITY, INFINITY, 0, pieces - 1);
    }
  });
  // The lookup copy, length fastest: the two lengths of a lookup share a cache line.
  const int n = first.n_;
  t.n_ = n;
  t.lengthScale_ = float(double(lengths - 1) / maxLength);
  t.invStepF_ = first.invStepF_;
  t.minValueF_ = first.minValueF_;
  t.interleaved_.resize(size_t(n) * size_t(n) * size_t(lengths));
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      PreintegratedSample* row = &t.interleaved_[(size_t(i) * size_t(n) + size_t(j)) * size_t(lengths)];
      for (int l = 0; l < lengths; ++l) {
        PreintegratedSample e = t.slices_[size_t(l)].entry(i, j);
        const double opacity = -std::expm1(-double(e.opticalDepth));
        e.color = opacity > 1e-12 ? vec3(dvec3(e.color) / opacity) : vec3(0.0f);
        row[l] = e;
      }
      row[0].color = row[1].color;  // the empty segment: the limit of short ones
    }
  return t;
}

bool PreintegrationTable3D::zeroOpacity(float smin, float smax) const {
  // 004 section 4.1: look up the segment from floor(smin) to ceil(smax) at the
  // largest length. Its optical depth is length times the mean extinction
  // over the whole value range, so it is zero exactly when every segment with
  // values inside the range is transparent.
  const PreintegrationTable2D& t = slices_.back();
  if (smin > smax) std::swap(smin, smax);
  const double lo = (double(smin) - t.params_.valueMin) * t.invStep_, hi = (double(smax) - t.params_.valueMin) * t.invStep_;
  const int i0 = std::clamp(int(std::floor(lo)), 0, t.n_ - 1), i1 = std::clamp(int(std::ceil(hi)), 0, t.n_ - 1);
  return t.entry(i0, i1).opticalDepth <= 0.0f;
}

void changedRange(const TransferFunction& a, const TransferFunction& b, double& lo, double& hi) {
  std::vector<double> cuts;
  for (const auto& p : a.colorPoints()) cuts.push_back(p.value);
  for (const auto& p : a.opacityPoints()) cuts.push_back(p.value);
  for (const auto& p : b.colorPoints()) cuts.push_back(p.value);
  for (const auto& p : b.opacityPoints()) cuts.push_back(p.value);
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
  lo = INFINITY;
  hi = -INFINITY;
  auto differs = [&](double s) { return a.extinction(s) != b.extinction(s) || a.color(s) != b.color(s); };
  // Both are linear between merged cuts: comparing at the ends (just inside) and the middle decides.
  for (size_t k = 0; k + 1 < cuts.size(); ++k) {
    const double x0 = cuts[k], x1 = cuts[k + 1];
    if (differs(std::nextafter(x0, x1)) || differs(0.5 * (x0 + x1)) || differs(std::nextafter(x1, x0))) {
      lo = std::min(lo, x0);
      hi = std::max(hi, x1);
    }
  }
  if (!cuts.empty()) {
    // Beyond the outermost points the end values hold, to infinity.
    if (differs(cuts.front() - 1.0) || differs(cuts.front())) lo = -INFINITY, hi = std::max(hi, cuts.front());
    if (differs(cuts.back() + 1.0) || differs(cuts.back())) hi = INFINITY, lo = std::min(lo, cuts.back());
  }
}

PreintegratedSample adjustLength(const PreintegratedSample& s, double from, double to) {
  if (from <= 0.0) return PreintegratedSample{};
  const double ratio = to / from;
  const double tau = double(s.opticalDepth), tau2 = tau * ratio;
  // C scales like the emitted fraction of a homogeneous slab; as tau -> 0 the ratio -> to/from.
  const double k = tau > 1e-8 ? -std::expm1(-tau2) / -std::expm1(-tau) : ratio;
  return PreintegratedSample{vec3(dvec3(s.color) * k), float(tau2)};
}

}  // namespace nimbus
