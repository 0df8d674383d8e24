// Pre-integration tables against fine numerical quadrature of the volume
// rendering integral, and the properties paper 001's digest lists.
#include <gtest/gtest.h>

#include <cstdio>

#include <random>

#include "nimbus/engine/medium.h"
#include "nimbus/media/preintegration.h"

namespace nimbus {
namespace {

// Reference: integrate a segment from sf to sb (linear s) of length d with
// `steps` homogeneous sub-steps, in double.
PreintegratedSample reference(const TransferFunction& tf, double sf, double sb, double d, int steps = 40000) {
  double T = 1.0, tau = 0.0;
  dvec3 c(0.0);
  const double h = d / steps;
  for (int k = 0; k < steps; ++k) {
    const double s = sf + (sb - sf) * (k + 0.5) / steps;
    const double sigma = tf.extinction(s);
    const dvec3 q = sigma * dvec3(tf.color(s));
    c += T * q * (h * oneMinusExpOverX(sigma * h));
    T *= std::exp(-sigma * h);
    tau += sigma * h;
  }
  return PreintegratedSample{vec3(c), float(tau)};
}

TransferFunction randomTf(uint32_t seed, int points) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<ColorPoint> c;
  std::vector<OpacityPoint> o;
  for (int i = 0; i < points; ++i) {
    c.push_back({u(rng), vec3(float(u(rng)), float(u(rng)), float(u(rng)))});
    o.push_back({u(rng), u(rng) < 0.3 ? 0.0 : u(rng)});
  }
  return TransferFunction::create(c, o).value();
}

PreintegrationParams params(PreintegrationMethod m, int n = 64, int q = 4) {
  PreintegrationParams p;
  p.resolution = n;
  p.method = m;
  p.exactSubdivisions = q;
  return p;
}

TEST(Preintegration, OpticalDepthIsExactForBothMethods) {
  const TransferFunction tf = randomTf(1, 20);
  for (auto method : {PreintegrationMethod::Fast, PreintegrationMethod::Exact}) {
    const auto t = PreintegrationTable2D::build(tf, params(method), 2.0);
    for (auto [i, j] : {std::pair{0, 63}, {10, 11}, {40, 3}, {25, 25}}) {
      const auto ref = reference(tf, t.nodeValue(i), t.nodeValue(j), 2.0, 200000);
      EXPECT_NEAR(t.entry(i, j).opticalDepth, ref.opticalDepth, 1e-5 * (1 + ref.opticalDepth)) << i << "," << j;
    }
  }
}

TEST(Preintegration, ExactTableMatchesQuadratureForRandomAndHighFrequencyTfs) {
  for (auto [seed, points, length] : {std::tuple{2u, 8, 1.0}, {3u, 64, 3.0}, {4u, 200, 0.5}}) {
    const TransferFunction tf = randomTf(seed, points);
    const auto t = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact, 96, 8), length);
    double worst = 0.0;
    for (int i = 0; i < 96; i += 7) {
      for (int j = 0; j < 96; j += 5) {
        const auto ref = reference(tf, t.nodeValue(i), t.nodeValue(j), length);
        for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(t.entry(i, j).color[c] - ref.color[c])));
      }
    }
    // Second order in the piece width (1/760 of the range here).
    EXPECT_LT(worst, 2e-3) << "seed " << seed << " points " << points;
  }
}

TEST(Preintegration, ExactConvergesWithSubdivision) {
  const TransferFunction tf = randomTf(5, 30);
  double previous = 1e9, first = 0.0;
  for (int q : {1, 2, 4, 8}) {
    const auto t = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact, 32, q), 4.0);
    double err = 0.0;
    for (int i = 0; i < 32; i += 3)
      for (int j = 0; j < 32; j += 4) {
        const auto ref = reference(tf, t.nodeValue(i), t.nodeValue(j), 4.0);
        err = std::max(err, double(glm::length(t.entry(i, j).color - ref.color)));
      }
    EXPECT_LT(err, previous) << "q = " << q;
    if (q == 1) first = err;
    previous = err;
  }
  EXPECT_LT(previous, first / 4.0) << "eight pieces per node interval should be far better than one";
}

// Measured worst differences (printed below): 0.00119 at d = 0.01 and
// 0.0279 at d = 0.05 (the O((tau d)^2) term); bounds 1.5x of them.
constexpr double kFastErrorD001 = 0.0018, kFastErrorD005 = 0.042;

TEST(Preintegration, FastMatchesExactWhenTauDIsSmall) {
  const TransferFunction tf = randomTf(6, 20);
  for (double d : {0.01, 0.05}) {
    const auto fast = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Fast), d);
    const auto exact = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact), d);
    double worst = 0.0;
    for (int i = 0; i < 64; ++i)
      for (int j = 0; j < 64; ++j)
        worst = std::max(worst, double(glm::length(fast.entry(i, j).color - exact.entry(i, j).color)));
    // The missing self-attenuation is O((tau d)^2); tau <= 13.8 here.
    std::printf("fast vs exact pre-integration, d = %g: worst colour difference %.4g\n", d, worst);
    EXPECT_LT(worst, (d < 0.02 ? kFastErrorD001 : kFastErrorD005)) << "d = " << d;
  }
}

TEST(Preintegration, SymmetryRangesAndBounds) {
  const TransferFunction tf = randomTf(7, 16);
  const vec3 cmax = tf.maxColor();
  const auto fast = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Fast), 5.0);
  const auto exact = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact), 5.0);
  for (int i = 0; i < 64; ++i) {
    for (int j = 0; j < 64; ++j) {
      for (const auto* t : {&fast, &exact}) {
        const auto& e = t->entry(i, j);
        ASSERT_TRUE(std::isfinite(e.opticalDepth) && std::isfinite(e.color.r));
        ASSERT_GE(e.opticalDepth, 0.0f);
        const float alpha = -std::expm1(-e.opticalDepth);
        ASSERT_LE(alpha, 1.0f);
        for (int c = 0; c < 3; ++c) {
          ASSERT_GE(e.color[c], 0.0f);
          // Never more than an opaque slab of the brightest colour could emit.
          ASSERT_LE(e.color[c], alpha * cmax[c] * 1.0001f + 1e-6f) << i << "," << j;
        }
        EXPECT_NEAR(e.opticalDepth, t->entry(j, i).opticalDepth, 1e-5f * (1 + e.opticalDepth));
      }
      EXPECT_NEAR(fast.entry(i, j).color.g, fast.entry(j, i).color.g, 1e-6f);  // fast C is symmetric
    }
  }
}

TEST(Preintegration, SelfAttenuatedColourIsNotSymmetric) {
  // Opaque and bright at low values, dark at high values.
  const TransferFunction tf =
      TransferFunction::create({{0.0, {1, 1, 1}}, {1.0, {0, 0, 0}}}, {{0.0, 0.99}, {1.0, 0.99}}).value();
  const auto exact = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact), 3.0);
  EXPECT_GT(exact.entry(0, 63).color.r, exact.entry(63, 0).color.r + 0.3f);
}

TEST(Preintegration, ContinuousAcrossTheDiagonal) {
  // A smooth TF: the step from the diagonal to its neighbour must vanish with the node spacing.
  const TransferFunction tf =
      TransferFunction::create({{0.0, {0.1f, 0.2f, 0.9f}}, {0.5, {0.9f, 0.6f, 0.1f}}, {1.0, {1, 1, 1}}},
                               {{0.0, 0.0}, {0.3, 0.6}, {0.7, 0.2}, {1.0, 0.95}})
          .value();
  for (auto method : {PreintegrationMethod::Fast, PreintegrationMethod::Exact}) {
    double previousJump = 1e9;
    for (int n : {32, 128, 512}) {
      const auto t = PreintegrationTable2D::build(tf, params(method, n, 2), 1.0);
      double jump = 0.0;
      for (int i = 0; i + 1 < n; ++i) {
        jump = std::max(jump, double(std::abs(t.entry(i, i + 1).opticalDepth - t.entry(i, i).opticalDepth)));
        jump = std::max(jump, double(glm::length(t.entry(i, i + 1).color - t.entry(i, i).color)));
      }
      EXPECT_LT(jump, previousJump);  // the step next to the diagonal shrinks with the node spacing
      previousJump = jump;
    }
    EXPECT_LT(previousJump, 0.05);
  }
}

TEST(Preintegration, SplittingASegmentAndCompositingEqualsTheWhole) {
  const TransferFunction tf = randomTf(9, 25);
  const auto whole = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact, 65, 4), 2.0);
  const auto half = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact, 65, 4), 1.0);
  for (auto [i, j] : {std::pair{0, 64}, {10, 30}, {50, 2}, {20, 22}}) {
    const int m = (i + j) / 2;
    const auto& a = half.entry(i, m);
    const auto& b = half.entry(m, j);
    const float Ta = std::exp(-a.opticalDepth);
    const vec3 c = a.color + Ta * b.color;
    EXPECT_NEAR(a.opticalDepth + b.opticalDepth, whole.entry(i, j).opticalDepth, 1e-5f);
    EXPECT_NEAR(c.r, whole.entry(i, j).color.r, 1e-5f);
    EXPECT_NEAR(c.b, whole.entry(i, j).color.b, 1e-5f);
  }
}

TEST(Preintegration, ConstantTfEqualsHomogeneousSlab) {
  const TransferFunction tf = TransferFunction::create({{0.0, {0.2f, 0.4f, 0.8f}}}, {{0.0, 0.3}}).value();
  const double tau = -std::log(0.7), d = 2.5;
  for (auto method : {PreintegrationMethod::Fast, PreintegrationMethod::Exact}) {
    const auto t = PreintegrationTable2D::build(tf, params(method), d);
    const auto& e = t.entry(5, 50);
    EXPECT_NEAR(e.opticalDepth, tau * d, 1e-6);
    if (method == PreintegrationMethod::Exact) {
      EXPECT_NEAR(e.color.b, 0.8 * (1 - std::exp(-tau * d)), 1e-6);
    }
  }
}

TEST(Preintegration, IncrementalUpdateIsBitIdenticalToRebuild) {
  const TransferFunction before = randomTf(10, 12);
  // Edit: move one opacity point and recolour one colour point.
  std::vector<OpacityPoint> o = before.opacityPoints();
  std::vector<ColorPoint> c = before.colorPoints();
  o[5].alpha = 0.77;
  c[3].color = vec3(0.1f, 0.9f, 0.3f);
  const TransferFunction after = TransferFunction::create(c, o).value();
  double lo, hi;
  changedRange(before, after, lo, hi);
  ASSERT_LT(lo, hi);
  auto p = params(PreintegrationMethod::Exact, 128, 2);
  auto table = PreintegrationTable2D::build(before, p, 1.5);
  table.update(after, lo, hi);
  const auto rebuilt = PreintegrationTable2D::build(after, p, 1.5);
  for (int i = 0; i < 128; ++i)
    for (int j = 0; j < 128; ++j) {
      ASSERT_EQ(table.entry(i, j).opticalDepth, rebuilt.entry(i, j).opticalDepth) << i << "," << j;
      ASSERT_EQ(table.entry(i, j).color, rebuilt.entry(i, j).color) << i << "," << j;
    }
  EXPECT_LT(table.lastUpdatedEntries(), size_t(128 * 128));  // it really was partial
  // No change: nothing to do.
  double lo2, hi2;
  changedRange(after, after, lo2, hi2);
  EXPECT_GT(lo2, hi2);
}

// zeroCorner(): the square of zero entries at the table's low corner, which
// the DVR kernel's clear steps rely on (a lookup inside it is zero). It
// follows the transfer function's clear range through build() and
// update(), for both methods.
TEST(Preintegration, ZeroCornerFollowsTheClearRange) {
  auto tfClearTo = [](double clearTo, double alphaThere) {
    return TransferFunction::create({{0.0, vec3(0.2f)}, {1.0, vec3(1.0f)}},
                                    {{0.0, 0.0}, {clearTo, alphaThere}, {1.0, 0.8}})
        .value();
  };
  for (const PreintegrationMethod m : {PreintegrationMethod::Exact, PreintegrationMethod::Fast}) {
    const auto p = params(m, 65, 4);  // nodes at k / 64: 0.5 is node 32
    const TransferFunction clear = tfClearTo(0.5, 0.0);
    PreintegrationTable2D table = PreintegrationTable2D::build(clear, p, 1.5);
    EXPECT_EQ(table.zeroCorner(), 32) << "method " << int(m);
    // Inside the square every lookup is zero; just past it, not.
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> below(0.0f, 31.999f / 64.0f);
    for (int k = 0; k < 1000; ++k) {
      const PreintegratedSample s = table.lookup(below(rng), below(rng));
      ASSERT_EQ(s.opticalDepth, 0.0f);
      ASSERT_EQ(s.color, vec3(0.0f));
    }
    EXPECT_GT(table.lookup(0.45f, 0.55f).opticalDepth, 0.0f);
    // An edit that makes the low range visible shrinks it; the edit back
    // restores it. Each time as a rebuild would have it.
    const TransferFunction faint = tfClearTo(0.25, 0.2);
    double lo, hi;
    changedRange(clear, faint, lo, hi);
    table.update(faint, lo, hi);
    EXPECT_EQ(table.zeroCorner(), PreintegrationTable2D::build(faint, p, 1.5).zeroCorner());
    EXPECT_LT(table.zeroCorner(), 16) << "method " << int(m);
    changedRange(faint, clear, lo, hi);
    table.update(clear, lo, hi);
    EXPECT_EQ(table.zeroCorner(), 32) << "method " << int(m);
    // Opaque from the bottom: no zero entry at (0, 0).
    const TransferFunction opaque =
        TransferFunction::create({{0.0, vec3(1.0f)}}, {{0.0, 0.3}, {1.0, 0.3}}).value();
    EXPECT_EQ(PreintegrationTable2D::build(opaque, p, 1.5).zeroCorner(), -1);
  }
}

TEST(Preintegration, ThreeDimensionalTableAndZeroOpacity) {
  const TransferFunction tf =
      TransferFunction::create({{0.0, {1, 1, 1}}}, {{0.0, 0.0}, {0.3, 0.0}, {0.6, 0.5}, {1.0, 0.9}}).value();
  auto p = params(PreintegrationMethod::Exact, 64, 2);
  const auto t3 = PreintegrationTable3D::build(tf, p, 9, 4.0);
  const auto t2 = PreintegrationTable2D::build(tf, p, 2.0);  // slice 4 of 0..8 is length 2
  EXPECT_EQ(t3.slice(4).entry(10, 50).opticalDepth, t2.entry(10, 50).opticalDepth);
  const auto s = t3.lookup(float(t2.nodeValue(10)), float(t2.nodeValue(50)), 2.0f);
  EXPECT_NEAR(s.opticalDepth, t2.entry(10, 50).opticalDepth, 1e-6f);
  EXPECT_EQ(t3.lookup(0.5f, 0.9f, 0.0f).opticalDepth, 0.0f);  // an empty segment
  EXPECT_TRUE(t3.zeroOpacity(0.0f, 0.25f));
  EXPECT_FALSE(t3.zeroOpacity(0.0f, 0.35f));
  EXPECT_FALSE(t3.zeroOpacity(0.9f, 0.95f));
  // Never discards what contributes: every segment inside a zero range is transparent.
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int k = 0; k < 2000; ++k) {
    float a = u(rng), b = u(rng);
    if (a > b) std::swap(a, b);
    if (t3.zeroOpacity(a, b)) {
      ASSERT_EQ(t3.lookup(a, b, u(rng) * 4.0f).opticalDepth, 0.0f) << a << " " << b;
    }
  }
}

// The 8-wide lookup the projected-tetrahedra raster uses gives every lane
// exactly lookupPerOpacity's bits, including clamped values and lengths, and
// zeros in the lanes it was not asked for.
TEST(Preintegration, EightWideLookupHasTheScalarBits) {
  const TransferFunction tf = TransferFunction::create({{0.0, {1, 0.5f, 0.2f}}, {1.0, {0.1f, 0.9f, 1}}},
                                                       {{0.0, 0.0}, {0.3, 0.1}, {0.6, 0.5}, {1.0, 0.9}})
                                  .value();
  const auto t3 = PreintegrationTable3D::build(tf, params(PreintegrationMethod::Exact, 64, 2), 33, 4.0);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.2f, 1.2f), len(-0.5f, 5.0f);
  for (int batch = 0; batch < 4000; ++batch) {
    alignas(32) float sf[8], sb[8], l[8];
    for (int k = 0; k < 8; ++k) sf[k] = u(rng), sb[k] = u(rng), l[k] = len(rng);
    const unsigned lanes = batch % 7 == 0 ? 0x5au : 0xffu;
    __m256 tau, r, g, b;
    t3.lookupPerOpacity8(_mm256_load_ps(sf), _mm256_load_ps(sb), _mm256_load_ps(l), lanes, tau, r, g, b);
    alignas(32) float tauOf[8], rOf[8], gOf[8], bOf[8];
    _mm256_store_ps(tauOf, tau);
    _mm256_store_ps(rOf, r);
    _mm256_store_ps(gOf, g);
    _mm256_store_ps(bOf, b);
    for (int k = 0; k < 8; ++k) {
      vec3 perOpacity(0.0f);
      const float expected = (lanes >> k) & 1u ? t3.lookupPerOpacity(sf[k], sb[k], l[k], perOpacity) : 0.0f;
      ASSERT_EQ(tauOf[k], expected) << batch << " lane " << k;
      ASSERT_EQ(vec3(rOf[k], gOf[k], bOf[k]), perOpacity) << batch << " lane " << k;
    }
  }
}

TEST(Preintegration, AdjustLengthIsExactForConstantSegments) {
  const TransferFunction tf = TransferFunction::create({{0.0, {0.5f, 0.5f, 0.5f}}}, {{0.0, 0.4}}).value();
  const auto a = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact), 1.0);
  const auto b = PreintegrationTable2D::build(tf, params(PreintegrationMethod::Exact), 1.7);
  const auto adjusted = adjustLength(a.entry(3, 3), 1.0, 1.7);
  EXPECT_NEAR(adjusted.opticalDepth, b.entry(3, 3).opticalDepth, 1e-6f);
  EXPECT_NEAR(adjusted.color.r, b.entry(3, 3).color.r, 1e-6f);
}

}  // namespace
}  // namespace nimbus
