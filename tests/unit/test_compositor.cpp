// The compositor against closed-form answers for homogeneous media, and the
// hard cases: zero-length segments, huge optical depth, pure emission,
// clipping at the surface, media order.
#include <gtest/gtest.h>

#include "nimbus/engine/compositor.h"

namespace nimbus {
namespace {

// L for a homogeneous slab of length l over a background.
vec3 slab(double sigma, const vec3& q, double l, const vec3& background) {
  const double T = std::exp(-sigma * l);
  const double k = sigma > 0 ? (1.0 - T) / sigma : l;
  return vec3(dvec3(q) * k + T * dvec3(background));
}

CompositeResult run(std::vector<std::vector<MediumSegment>> media, float tSurface, vec3 background) {
  std::vector<SegmentSpan> spans;
  for (auto& m : media) spans.emplace_back(m);
  Compositor c;
  return c.composite(spans, tSurface, background);
}

void expectNear(const vec3& a, const vec3& b, float tol) {
  EXPECT_NEAR(a.r, b.r, tol);
  EXPECT_NEAR(a.g, b.g, tol);
  EXPECT_NEAR(a.b, b.b, tol);
}

TEST(Compositor, NoMediaShowsTheSurface) {
  const CompositeResult r = run({}, 5.0f, vec3(0.3f, 0.2f, 0.1f));
  EXPECT_EQ(r.radiance, vec3(0.3f, 0.2f, 0.1f));
  EXPECT_EQ(r.transmittance, 1.0f);
}

TEST(Compositor, HomogeneousSlabMatchesClosedForm) {
  const vec3 q(0.2f, 0.1f, 0.05f), bg(0.5f, 0.6f, 0.7f);
  for (double sigma : {0.0, 1e-6, 0.01, 0.5, 3.0, 40.0}) {
    const CompositeResult r = run({{homogeneousSegment(1.0f, 4.0f, float(sigma), q)}}, 10.0f, bg);
    expectNear(r.radiance, slab(sigma, q, 3.0, bg), 1e-6f);
    EXPECT_NEAR(r.transmittance, std::exp(-sigma * 3.0), 1e-6);
  }
}

TEST(Compositor, SplittingASegmentChangesNothing) {
  const vec3 q(0.3f, 0.2f, 0.1f), bg(0.1f);
  const CompositeResult whole = run({{homogeneousSegment(2.0f, 6.0f, 0.7f, q)}}, 100.0f, bg);
  const CompositeResult split =
      run({{homogeneousSegment(2.0f, 3.3f, 0.7f, q), homogeneousSegment(3.3f, 6.0f, 0.7f, q)}}, 100.0f, bg);
  expectNear(split.radiance, whole.radiance, 1e-6f);
  EXPECT_NEAR(split.transmittance, whole.transmittance, 1e-6f);
}

TEST(Compositor, OverlappingMediaAddExtinctionAndEmission) {
  // A on [1, 5], B on [3, 8]: pieces [1,3] A, [3,5] A+B, [5,8] B.
  const float sa = 0.4f, sb = 0.9f;
  const vec3 qa(0.3f, 0.0f, 0.1f), qb(0.0f, 0.2f, 0.4f), bg(0.2f, 0.3f, 0.4f);
  const vec3 expected = slab(sa, qa, 2.0, slab(sa + sb, qa + qb, 2.0, slab(sb, qb, 3.0, bg)));
  const CompositeResult r =
      run({{homogeneousSegment(1.0f, 5.0f, sa, qa)}, {homogeneousSegment(3.0f, 8.0f, sb, qb)}}, 50.0f, bg);
  expectNear(r.radiance, expected, 1e-6f);
  EXPECT_NEAR(r.transmittance, std::exp(-(sa * 4.0 + sb * 5.0)), 1e-6);
  // The order in which media are listed does not matter.
  const CompositeResult swapped =
      run({{homogeneousSegment(3.0f, 8.0f, sb, qb)}, {homogeneousSegment(1.0f, 5.0f, sa, qa)}}, 50.0f, bg);
  expectNear(swapped.radiance, r.radiance, 1e-7f);
}

TEST(Compositor, NestedAndIdenticalOverlaps) {
  const vec3 q(0.1f, 0.2f, 0.3f), bg(0.0f);
  // Two identical boxes equal one box of twice the density and emission.
  const CompositeResult twice = run({{homogeneousSegment(1.0f, 3.0f, 0.5f, q)}, {homogeneousSegment(1.0f, 3.0f, 0.5f, q)}},
                                    9.0f, bg);
  const CompositeResult doubled = run({{homogeneousSegment(1.0f, 3.0f, 1.0f, 2.0f * q)}}, 9.0f, bg);
  expectNear(twice.radiance, doubled.radiance, 1e-6f);
  EXPECT_NEAR(twice.transmittance, doubled.transmittance, 1e-6f);
  // A box nested inside another.
  const vec3 expected = slab(0.2, q, 1.0, slab(0.2 + 0.8, q + q * 3.0f, 2.0, slab(0.2, q, 1.0, bg)));
  const CompositeResult nested =
      run({{homogeneousSegment(0.0f, 4.0f, 0.2f, q)}, {homogeneousSegment(1.0f, 3.0f, 0.8f, 3.0f * q)}}, 9.0f, bg);
  expectNear(nested.radiance, expected, 1e-6f);
}

TEST(Compositor, SurfaceClipsMedia) {
  const vec3 q(0.2f), bg(1.0f, 0.5f, 0.25f);
  // Entirely behind the surface: nothing.
  const CompositeResult behind = run({{homogeneousSegment(6.0f, 9.0f, 2.0f, q)}}, 5.0f, bg);
  EXPECT_EQ(behind.radiance, bg);
  // Cut by the surface (a mesh inside a medium).
  const CompositeResult cut = run({{homogeneousSegment(2.0f, 9.0f, 0.3f, q)}}, 5.0f, bg);
  expectNear(cut.radiance, slab(0.3, q, 3.0, bg), 1e-6f);
  // The same through the overlap path.
  const CompositeResult cut2 =
      run({{homogeneousSegment(2.0f, 9.0f, 0.3f, q)}, {homogeneousSegment(4.0f, 7.0f, 0.0f, vec3(0.0f))}}, 5.0f, bg);
  expectNear(cut2.radiance, cut.radiance, 1e-6f);
}

TEST(Compositor, ZeroLengthSegments) {
  const vec3 bg(0.5f);
  // A zero-length segment with no optical depth and no radiance changes nothing.
  const CompositeResult empty = run({{MediumSegment{3.0f, 3.0f, 0.0f, vec3(0.0f)}}}, 10.0f, bg);
  EXPECT_EQ(empty.radiance, bg);
  // A zero-length layer (an isosurface) is composited at its depth, also inside another medium.
  const MediumSegment layer{3.0f, 3.0f, 1.0f, vec3(0.4f)};
  const CompositeResult alone = run({{layer}}, 10.0f, bg);
  expectNear(alone.radiance, vec3(0.4f) + float(std::exp(-1.0)) * bg, 1e-6f);
  const vec3 q(0.1f);
  const CompositeResult inside = run({{homogeneousSegment(1.0f, 5.0f, 0.5f, q)}, {layer}}, 10.0f, bg);
  const vec3 afterLayer = slab(0.5, q, 2.0, bg);
  const vec3 expected = slab(0.5, q, 2.0, vec3(0.4f) + float(std::exp(-1.0)) * afterLayer);
  expectNear(inside.radiance, expected, 1e-6f);
  // A zero-length homogeneous segment (s_f == s_b at zero length) is finite and empty.
  const MediumSegment degenerate = homogeneousSegment(2.0f, 2.0f, 5.0f, vec3(1.0f));
  EXPECT_EQ(degenerate.opticalDepth, 0.0f);
  EXPECT_EQ(degenerate.radiance, vec3(0.0f));
}

TEST(Compositor, HugeOpticalDepthStaysFinite) {
  const vec3 q(0.3f, 0.6f, 0.9f), bg(100.0f);
  for (float sigma : {1e4f, 1e12f, 1e30f, 3.4e38f}) {
    const CompositeResult r = run({{homogeneousSegment(1.0f, 2.0f, sigma, q)}}, 10.0f, bg);
    EXPECT_TRUE(std::isfinite(r.radiance.r) && std::isfinite(r.radiance.g) && std::isfinite(r.radiance.b));
    EXPECT_EQ(r.transmittance, 0.0f);
    // An opaque emitter shows q / sigma.
    expectNear(r.radiance, q / sigma, 1e-6f);
    // Also when it overlaps another medium.
    const CompositeResult o =
        run({{homogeneousSegment(1.0f, 2.0f, sigma, q)}, {homogeneousSegment(0.5f, 3.0f, 0.1f, q)}}, 10.0f, bg);
    EXPECT_TRUE(std::isfinite(o.radiance.r) && std::isfinite(o.radiance.g) && std::isfinite(o.radiance.b));
    EXPECT_EQ(o.transmittance, 0.0f);
  }
}

TEST(Compositor, PureEmissionAndInfiniteSurfaceDepth) {
  const vec3 q(0.25f, 0.5f, 1.0f);
  const CompositeResult r = run({{homogeneousSegment(0.0f, 4.0f, 0.0f, q)}}, kInfinity, vec3(0.0f));
  expectNear(r.radiance, 4.0f * q, 1e-6f);
  EXPECT_EQ(r.transmittance, 1.0f);
}

TEST(Compositor, OneMinusExpOverXIsContinuous) {
  EXPECT_DOUBLE_EQ(oneMinusExpOverX(0.0), 1.0);
  // Both sides of the switch between series and expm1 agree.
  EXPECT_NEAR(oneMinusExpOverX(0.99999e-4), oneMinusExpOverX(1.00001e-4), 1e-9);
  EXPECT_NEAR(oneMinusExpOverX(1.0), 1.0 - std::exp(-1.0), 1e-15);
  EXPECT_NEAR(oneMinusExpOverX(1e30), 1e-30, 1e-40);
}

}  // namespace
}  // namespace nimbus
