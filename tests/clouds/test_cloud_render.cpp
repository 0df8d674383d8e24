// Cloud rendering against references: projected tetrahedra against exact
// ray integration over the same mesh (camera outside, inside, and with the
// near plane through the cloud), the C-LOD mesh converging to the
// full-resolution lattice as c grows, depth compositing with opaque
// geometry, the zero-opacity test, and thread-count independence.
#include <gtest/gtest.h>

#include <cstdio>

#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/clouds/module.h"
#include "nimbus/engine/parallel.h"
#include "test_support.h"
#include "../volumes/volume_test_scene.h"

namespace nimbus {
namespace {

constexpr int W = 96, H = 64;

struct Options {
  CloudRenderMode mode = CloudRenderMode::Projected;
  float accuracy = 100.0f;
  bool zeroOpacityTest = true;
  bool withCloud = true;
  int threads = 0;  // the renderer's (0: all cores)
  ProjectionResolution resolution = ProjectionResolution::Full;
};

struct Rendered {
  FrameImage image;
  double tetrahedra = 0.0;
  double fragments = 0.0, upsampleMisses = 0.0;
  int threads = 0;  // what the renderer ran with
};

Rendered render(CloudTestCase c, const Options& o) {
  CloudTestScene s = makeCloudTestScene(c, o.mode);
  Cloud& cloud = s.registry.get<Cloud>(s.cloud);
  cloud.lod.accuracy = o.accuracy;
  cloud.zeroOpacityTest = o.zeroOpacityTest;
  cloud.resolution = o.resolution;
  if (!o.withCloud) s.registry.remove<Cloud>(s.cloud);
  Engine engine(std::move(s.registry));
  registerCloudsSystems(engine);
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  const FrameTime time{0, 0.0, 0.0};
  engine.update(time, profiler);
  engine.prepareView(time, W, H, profiler);
  FrameDescription frame = engine.extract(time, W, H, profiler);
  RenderSettings settings;
  settings.threads = o.threads;
  Renderer renderer(settings);
  Rendered out;
  out.threads = renderer.threadCount();
  const Status st = renderer.render(frame, out.image, profiler);
  EXPECT_TRUE(st.ok());
  profiler.endFrame();
  out.tetrahedra = profiler.lastFrame()->counter("clouds/tetrahedra");
  out.fragments = profiler.lastFrame()->counter("clouds/fragments");
  out.upsampleMisses = profiler.lastFrame()->counter("clouds/upsampleMisses");
  return out;
}

FrameImage image(CloudTestCase c, const Options& o) { return render(c, o).image; }

using test::Diff;
using test::relative;

void save(const FrameImage& img, const std::string& name) {
  EXPECT_TRUE(writePng(test::outputDir("clouds-" + name) / "image.png", img).ok());
}

std::string caseName(CloudTestCase c) { return cloudTestCaseName(c); }

class CloudPaths : public ::testing::TestWithParam<CloudTestCase> {};

// Reduced resolution against full resolution, relative to the brightest
// pixel: about 1.5x the largest measured over the four cases (printed by
// ReducedResolutionIsCloseToFullResolution; docs/clouds.md). Measured at
// 96x64 (a 48x32 and a 24x16 coarse image): RMSE 0.0127 and 0.032, max
// 0.19 and 0.35, both at the cloud's silhouette against the sky (outside,
// mesh-inside); inside and near-plane 10-20x less.
constexpr double kHalfRmse = 0.019, kHalfMax = 0.29, kQuarterRmse = 0.048, kQuarterMax = 0.53;

// Shirley-Tuchman interpolates the front and back scalars and the thickness
// linearly across each projected triangle, exact for a parallel projection;
// under perspective the error grows with a tetrahedron's angular size, so it
// is largest with the camera inside the cloud. Tolerances (relative to the
// brightest pixel) from measurement with margin: see docs/clouds.md.
TEST_P(CloudPaths, ProjectedTetrahedraMatchExactRayIntegration) {
  const CloudTestCase c = GetParam();
  Options pt, ray;
  ray.mode = CloudRenderMode::RayCast;
  const FrameImage a = image(c, pt), b = image(c, ray);
  save(a, caseName(c) + "-projected");
  save(b, caseName(c) + "-exact");
  const Diff d = relative(a, b);
  std::printf("%s: projected vs exact: relative RMSE %.3g, max %.3g\n", caseName(c).c_str(), d.rmse, d.max);
  // Per case, about 1.5x the measured relative RMSE and max (printed above):
  // outside and mesh-inside 6.6e-7 and 1.2e-5, near-plane 3.2e-5 and 3.7e-4,
  // inside (the perspective error of the largest tetrahedra) 3.2e-3 and 0.042.
  struct Bound {
    double rmse, max;
  };
  const Bound bound = c == CloudTestCase::Inside      ? Bound{4.8e-3, 0.063}
                      : c == CloudTestCase::NearPlane ? Bound{4.8e-5, 5.5e-4}
                                                      : Bound{1.0e-6, 1.9e-5};
  EXPECT_LT(d.rmse, bound.rmse);
  EXPECT_LT(d.max, bound.max);
}

// With c huge every node is refined, the mesh is the lattice itself, and the
// exact path over it is the full-resolution reference to rounding.
TEST_P(CloudPaths, FullyRefinedMeshIsTheFullResolutionReference) {
  Options fine, ref;
  fine.mode = CloudRenderMode::RayCast;
  fine.accuracy = 1e9f;
  ref.mode = CloudRenderMode::Reference;
  const FrameImage a = image(GetParam(), fine), b = image(GetParam(), ref);
  save(b, caseName(GetParam()) + "-reference");
  const Diff d = relative(a, b);
  EXPECT_LT(d.max, 1e-5);
}

// The zero-opacity test only drops what cannot absorb: the image is the
// same with and without it, and fewer tetrahedra are drawn.
TEST_P(CloudPaths, ZeroOpacityTestNeverDropsAContributingTetrahedron) {
  for (CloudRenderMode mode : {CloudRenderMode::Projected, CloudRenderMode::RayCast}) {
    Options with, without;
    with.mode = without.mode = mode;
    without.zeroOpacityTest = false;
    const Rendered a = render(GetParam(), with), b = render(GetParam(), without);
    EXPECT_LT(test::maxAbs(a.image, b.image), 1e-6) << int(mode);
    EXPECT_LT(a.tetrahedra, b.tetrahedra);
  }
}

// Clouds rasterised at half and a quarter of the image's resolution and
// upsampled by depth (ProjectionBuffer) against the full-resolution
// projection: close, with a quarter and a sixteenth of the fragments
// (positive control: the reduced path really skipped work). In mesh-inside
// the box's silhouette crosses the cloud: there no coarse pixel may lend
// its cloud to the box's pixels or the box's depth to the cloud's.
TEST_P(CloudPaths, ReducedResolutionIsCloseToFullResolution) {
  const CloudTestCase c = GetParam();
  Options full;
  const Rendered reference = render(c, full);
  for (ProjectionResolution r : {ProjectionResolution::Half, ProjectionResolution::Quarter}) {
    Options reduced;
    reduced.resolution = r;
    const Rendered a = render(c, reduced);
    save(a.image, caseName(c) + (r == ProjectionResolution::Half ? "-half" : "-quarter"));
    const Diff d = relative(a.image, reference.image);
    std::printf("%s at 1/%d: relative RMSE %.3g, max %.3g, fragments %.0f of %.0f, %.0f pixels crossed\n",
                caseName(c).c_str(), int(r), d.rmse, d.max, a.fragments, reference.fragments, a.upsampleMisses);
    const double factor = double(int(r));
    EXPECT_LT(a.fragments, 1.3 * reference.fragments / (factor * factor));
    EXPECT_GT(a.fragments, 0.0);
    EXPECT_LT(d.rmse, r == ProjectionResolution::Half ? kHalfRmse : kQuarterRmse);
    EXPECT_LT(d.max, r == ProjectionResolution::Half ? kHalfMax : kQuarterMax);
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, CloudPaths, ::testing::ValuesIn(allCloudTestCases()), [](const auto& param) {
  std::string n = cloudTestCaseName(param.param);
  for (char& ch : n)
    if (ch == '-') ch = '_';
  return n;
});

// An opaque box inside the cloud: projected fragments are clipped at the
// surface depth exactly as the reference's rays stop there.
TEST(CloudCompositing, OpaqueGeometryInsideTheCloudMatchesTheReference) {
  Options pt, ref, noCloud;
  pt.accuracy = 1e9f;
  ref.mode = CloudRenderMode::Reference;
  noCloud.withCloud = false;
  const FrameImage a = image(CloudTestCase::MeshInside, pt), b = image(CloudTestCase::MeshInside, ref);
  const FrameImage bare = image(CloudTestCase::MeshInside, noCloud);
  const FrameImage noBox = image(CloudTestCase::Outside, ref);
  const Diff d = relative(a, b);
  std::printf("mesh inside: projected vs reference: relative RMSE %.5f, max %.4f\n", d.rmse, d.max);
  EXPECT_LT(d.rmse, 0.002);
  EXPECT_LT(d.max, 0.01);
  // Not a trivial match: the box changes the cloud's pixels, and the cloud
  // changes the box's.
  int boxChangesCloud = 0, cloudChangesBox = 0;
  for (size_t i = 0; i < b.color.size(); ++i) {
    boxChangesCloud += glm::length(b.color[i] - noBox.color[i]) > 0.01f;
    cloudChangesBox += glm::length(b.color[i] - bare.color[i]) > 0.01f && glm::length(bare.color[i] - noBox.color[i]) > 0.01f;
  }
  EXPECT_GT(boxChangesCloud, 20);
  EXPECT_GT(cloudChangesBox, 20);
}

// Image error against the full-resolution reference falls as c grows (the
// curve is printed; docs/clouds.md records it).
TEST(CloudLodConvergence, ErrorFallsAsAccuracyGrows) {
  Options ref;
  ref.mode = CloudRenderMode::Reference;
  const FrameImage reference = image(CloudTestCase::Outside, ref);
  std::vector<double> errors;
  for (float c : {0.0f, 2.0f, 8.0f, 32.0f, 128.0f, 512.0f, 1e9f}) {
    Options o;
    o.mode = CloudRenderMode::RayCast;
    o.accuracy = c;
    const Rendered r = render(CloudTestCase::Outside, o);
    const Diff d = relative(r.image, reference);
    std::printf("c = %g: %g tetrahedra, relative RMSE %.6f, max %.5f\n", double(c), r.tetrahedra, d.rmse, d.max);
    errors.push_back(d.rmse);
  }
  for (size_t i = 1; i < errors.size(); ++i) EXPECT_LE(errors[i], errors[i - 1] * 1.05 + 1e-7) << i;
  EXPECT_GT(errors.front(), 10.0 * errors[errors.size() - 2]);
  EXPECT_LT(errors.back(), 1e-6);
}

// One thread against four, asked for explicitly, so that a one-core runner
// runs four too (TBB would otherwise stay at the core count); the control
// is the renderer's own thread count.
TEST(CloudDeterminism, SameImageOnOneAndFourThreads) {
  for (CloudRenderMode mode : {CloudRenderMode::Projected, CloudRenderMode::RayCast}) {
    Options o;
    o.mode = mode;
    Rendered one, four;
    {
      ParallelismLimit limit(1);
      o.threads = 1;
      one = render(CloudTestCase::Inside, o);
    }
    {
      ParallelismLimit limit(4);
      o.threads = 4;
      four = render(CloudTestCase::Inside, o);
    }
    EXPECT_EQ(one.threads, 1);
    EXPECT_EQ(four.threads, 4);
    EXPECT_EQ(test::maxAbs(one.image, four.image), 0.0) << int(mode);
  }
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// Two entities sharing one cloud field are two clouds: each keeps its own
// C-LOD, lighting and projection buffer (VolumeResources::CloudState per
// entity), and the shared asset is never written to.
TEST(CloudEntities, TwoEntitiesSharingAFieldRenderAsTwoClouds) {
  auto scene = [](bool first, bool second) {
    CloudTestScene s = makeCloudTestScene(CloudTestCase::Outside);
    Registry& r = s.registry;
    const Cloud shared = r.get<Cloud>(s.cloud);  // the same field pointer
    if (!first) r.remove<Cloud>(s.cloud);
    if (second) {
      const Entity b = r.create();
      r.emplace<Transform>(b, Transform{vec3(1500.0f, 100.0f, 0.0f), glm::angleAxis(0.7f, vec3(0, 1, 0)), vec3(1.0f)});
      r.emplace<Cloud>(b, shared);
    }
    const vec3 eye(-1200.0f, 500.0f, 2600.0f), target(750.0f, 0.0f, 0.0f);
    r.get<Transform>(s.camera) = Transform{eye, lookAtRotation(eye, target), vec3(1.0f)};
    return std::move(s.registry);
  };
  auto shot = [](Registry r) {
    const std::vector<float> before = [&] {
      std::vector<float> light;
      r.view<Cloud>().each([&](Entity, const Cloud& c) { light = c.field->light(); });
      return light;
    }();
    Engine engine(std::move(r));
    registerCloudsSystems(engine);
    Profiler profiler;
    profiler.beginFrame(0, 0.0);
    engine.update(FrameTime{}, profiler);
    engine.prepareView(FrameTime{}, W, H, profiler);
    FrameDescription frame = engine.extract(FrameTime{}, W, H, profiler);
    FrameImage image;
    Renderer renderer;
    EXPECT_TRUE(renderer.render(frame, image, profiler).ok());
    // The asset's light is untouched: lighting went into the entities' copies.
    engine.registry().view<Cloud>().each([&](Entity, const Cloud& c) { EXPECT_EQ(c.field->light(), before); });
    return image;
  };
  const FrameImage a = shot(scene(true, false)), b = shot(scene(false, true)), both = shot(scene(true, true));
  const FrameImage none = shot(scene(false, false));
  int onlyA = 0, onlyB = 0;
  double worst = 0.0;
  for (size_t i = 0; i < both.color.size(); ++i) {
    const bool inA = glm::length(a.color[i] - none.color[i]) > 1e-3f, inB = glm::length(b.color[i] - none.color[i]) > 1e-3f;
    if (inA == inB) continue;
    (inA ? onlyA : onlyB) += 1;
    worst = std::max(worst, double(glm::length(both.color[i] - (inA ? a.color[i] : b.color[i]))));
  }
  save(both, "two-entities");
  EXPECT_GT(onlyA, 40);  // measured 132 and 63 of the 96 x 64 pixels
  EXPECT_GT(onlyB, 40);
  EXPECT_LT(worst, 1e-5);  // where one cloud alone covers the pixel, it is that cloud's picture
}

}  // namespace
}  // namespace nimbus
