// Paper 003's multimodal setting (issue 15): modalities of different
// resolutions and placements, not aligned, each with its transfer function
// and a selection (a value range, a spatial region), fused where they
// overlap by the compositor's physical rule (extinctions add). The
// selections select exactly; a static modality with a time-varying one
// gives, through the time-varying one's T-Buffer, every frame bit for bit
// as casting every pixel; the built-in multimodal scenes play.
#include <gtest/gtest.h>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/engine/components.h"
#include "nimbus/volumes/trle.h"
#include "volume_test_scene.h"

namespace nimbus {
namespace {

// A shell (100) around a core (200): two values a selection can tell apart.
std::shared_ptr<VolumeGrid> shellAndCore(int n) {
  auto g = VolumeGrid::create(glm::ivec3(n), vec3(0.2f / float(n - 1)), VoxelType::UInt8, "shell and core").value();
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const float r = glm::length(vec3(x, y, z) / float(n - 1) - 0.5f);
        g->at(x, y, z) = r < 0.2f ? 200.0f : r < 0.4f ? 100.0f : 0.0f;
      }
  g->finalize();
  return g;
}

VolumeActor shellActor() {
  VolumeActor a;
  a.grid = shellAndCore(40);
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{0.0, vec3(1.0f)}, {100.0, vec3(0.2f, 0.5f, 1.0f)}, {200.0, vec3(1.0f, 0.6f, 0.2f)}}, {{0.0, 0.0}, {50.0, 0.0}, {100.0, 0.3}, {200.0, 0.8}}));
  a.tableResolution = 128;
  return a;
}

size_t differing(const FrameImage& a, const FrameImage& b) {
  size_t n = 0;
  for (size_t i = 0; i < a.color.size(); ++i) n += a.color[i] != b.color[i];
  return n;
}

TEST(Selection, WindowedTransferFunctionIsZeroOutsideAndTheSameInside) {
  const TransferFunction full = *shellActor().transferFunction;
  const TransferFunction tf = full.windowed(80.0, 150.0);
  for (double s = 0.0; s <= 255.0; s += 0.5) {
    if (s < 80.0 || s > 150.0) {
      EXPECT_EQ(tf.extinction(s), 0.0) << s;
    } else if (s > 80.0 && s < 150.0) {
      EXPECT_NEAR(tf.extinction(s), full.extinction(s), 1e-12 * (1.0 + full.extinction(s))) << s;
    }
  }
  EXPECT_GT(tf.extinction(120.0), 0.0) << "control";
  EXPECT_NEAR(tf.integrateExtinction(90.0, 140.0), full.integrateExtinction(90.0, 140.0), 1e-9);
  EXPECT_EQ(tf.integrateExtinction(0.0, 79.0), 0.0);
  // The ends are selected, one ulp outside is not.
  EXPECT_NEAR(tf.extinction(80.0), full.extinction(80.0), 1e-12);
  EXPECT_NEAR(tf.extinction(150.0), full.extinction(150.0), 1e-12);
  EXPECT_EQ(tf.extinction(std::nextafter(150.0, 1e9)), 0.0);
  EXPECT_EQ(tf.extinction(std::nextafter(80.0, -1e9)), 0.0);
  // A single value selected; a step at the window's end kept as it was.
  const TransferFunction point = full.windowed(100.0, 100.0);
  EXPECT_NEAR(point.extinction(100.0), full.extinction(100.0), 1e-12);
  EXPECT_EQ(point.extinction(99.0), 0.0);
  const TransferFunction step =
      TransferFunction::create({{0.0, vec3(1.0f)}}, {{0.0, 0.0}, {0.5, 0.0}, {0.5, 1.0}, {1.0, 1.0}})->windowed(0.0, 0.5);
  for (double v : {0.1, 0.25, 0.4999}) EXPECT_EQ(step.extinction(v), 0.0) << v << ": below the step, as the original";
  EXPECT_GT(step.extinction(0.5), 0.0) << "at the step, its right side, as the original";
  EXPECT_EQ(step.extinction(0.6), 0.0);
}

// A value range selects samples: one holding every value renders as no
// selection does (to the table's resolution: the window adds two points);
// one holding only the core hides the shell (the core alone differs from
// the whole); one holding no visible value leaves the background.
TEST(Selection, AValueRangeCompositesOnlyTheSamplesInIt) {
  const FrameImage none = test::renderFrame(*test::volumeScene(shellActor()), 64, 48, 0.0);
  VolumeActor all = shellActor();
  all.selectValues = std::make_pair(-1.0f, 300.0f);
  const FrameImage whole = test::renderFrame(*test::volumeScene(all), 64, 48, 0.0);
  EXPECT_LT(test::maxAbs(whole, none), 2e-3) << "every value selected";
  VolumeActor core = shellActor();
  core.selectValues = std::make_pair(150.0f, 255.0f);
  const FrameImage coreOnly = test::renderFrame(*test::volumeScene(core), 64, 48, 0.0);
  EXPECT_GT(differing(coreOnly, none), 200u) << "the shell no longer covers the core";
  VolumeActor nothing = shellActor();
  nothing.selectValues = std::make_pair(1.0f, 40.0f);  // only values the TF makes transparent
  VolumeActor absent = shellActor();
  absent.transferFunction = std::make_shared<TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}}, {{0.0, 0.0}}));
  EXPECT_TRUE(test::renderFrame(*test::volumeScene(nothing), 64, 48, 0.0).color ==
              test::renderFrame(*test::volumeScene(absent), 64, 48, 0.0).color);
}

// A region selects positions: a region holding the whole volume changes
// nothing (bit for bit); half the volume equals the cutting plane at its
// face (the same clip); a region outside the volume leaves the background.
TEST(Selection, ARegionCompositesOnlyTheSamplesInIt) {
  const FrameImage none = test::renderFrame(*test::volumeScene(shellActor()), 64, 48, 0.0);
  VolumeActor big = shellActor();
  big.selectRegion = Aabb{vec3(-1.0f), vec3(1.0f)};
  EXPECT_TRUE(test::renderFrame(*test::volumeScene(big), 64, 48, 0.0).color == none.color);
  VolumeActor half = shellActor();
  half.selectRegion = Aabb{vec3(-1.0f), vec3(0.01f, 1.0f, 1.0f)};
  VolumeActor cut = shellActor();
  cut.cuttingPlanes.push_back(CuttingPlane{vec3(1.0f, 0.0f, 0.0f), 0.01f});
  const FrameImage halfImage = test::renderFrame(*test::volumeScene(half), 64, 48, 0.0);
  EXPECT_TRUE(halfImage.color == test::renderFrame(*test::volumeScene(cut), 64, 48, 0.0).color);
  EXPECT_GT(differing(halfImage, none), 200u) << "control: the region cut";
  VolumeActor outside = shellActor();
  outside.selectRegion = Aabb{vec3(0.5f), vec3(0.6f)};
  VolumeActor absent = shellActor();
  absent.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create({{0.0, vec3(1.0f)}}, {{0.0, 0.0}}));
  EXPECT_TRUE(test::renderFrame(*test::volumeScene(outside), 64, 48, 0.0).color ==
              test::renderFrame(*test::volumeScene(absent), 64, 48, 0.0).color);
}

// Two modalities, not aligned: the static shell-and-core (40^3) and
// Movingball (32^3, 10 frames) on a grid turned 35 degrees and smaller,
// selected by value, moving through the shell. With the ball's T-Buffer
// every frame equals casting every pixel bit for bit; the modalities
// overlap (the compositor interleaves them) and pixels are kept.
TEST(Multimodal, NonAlignedModalitiesWithATBufferEqualCastingEveryPixel) {
  auto scene = [](bool temporal) {
    VolumeActor shell = shellActor();
    shell.selectRegion = Aabb{vec3(-1.0f), vec3(1.0f, 1.0f, 0.03f)};  // the front cut away: the ball shows inside
    auto engine = test::volumeScene(shell);
    VolumeActor ball;
    ball.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
        {{0.0, vec3(1.0f, 0.3f, 0.1f)}, {255.0, vec3(1.0f, 0.9f, 0.5f)}}, {{0.0, 0.0}, {60.0, 0.0}, {255.0, 0.7}}));
    ball.tableResolution = 64;
    ball.shading = true;
    ball.shadingGradient = ShadingGradient::LiveCentral;
    ball.selectValues = std::make_pair(100.0f, 255.0f);
    ball.temporalBuffer = temporal;
    ball.temporalFallback = 1.0f;
    EXPECT_TRUE(playSeries(ball, *makeMovingballSeries(32, 10), 1.0, false));
    Registry& r = engine->registry();
    const Entity e = r.create();
    r.emplace<Transform>(e, Transform{vec3(0.0f, 0.05f, 0.0f), glm::angleAxis(glm::radians(35.0f), glm::normalize(vec3(0.2f, 1.0f, 0.4f))),
                                      vec3(3.0f)});
    r.emplace<VolumeActor>(e, std::move(ball));
    return engine;
  };
  auto coherent = scene(true), brute = scene(false);
  double kept = 0.0, overlap = 0.0;
  for (int f = 0; f < 10; ++f) {
    Profiler p;
    const FrameImage c = test::renderFrame(*coherent, 64, 48, double(f) + 0.01, {}, &p);
    EXPECT_TRUE(c.color == test::renderFrame(*brute, 64, 48, double(f) + 0.01).color) << "frame " << f;
    kept += test::counter(p, "volumes/tbufferReused");
    overlap += test::counter(p, "media/overlapRays");
  }
  EXPECT_GT(overlap, 0.0) << "control: the modalities overlap along some rays";
  EXPECT_GT(kept, 0.0) << "control: the ball's buffer kept pixels";
}

// A static actor with stillViewBuffer keeps its answers while the view
// and its grid stay the same: from the third frame every pixel is kept and
// no sample is taken, each frame equal to casting every pixel; a camera
// move and an edit of the grid (its version) start it over. Control:
// without it, every frame casts.
TEST(Multimodal, AStaticActorKeepsItsAnswersUntilTheViewOrTheGridChanges) {
  VolumeActor kept = shellActor();
  kept.stillViewBuffer = true;
  kept.grid = std::make_shared<VolumeGrid>(*kept.grid);  // its own, to edit
  auto engine = test::volumeScene(kept);
  auto brute = test::volumeScene(shellActor());
  auto frame = [&](double t, const char* what) {
    Profiler p;
    const FrameImage c = test::renderFrame(*engine, 64, 48, t, {}, &p);
    const FrameImage b = test::renderFrame(*brute, 64, 48, t);
    EXPECT_TRUE(c.color == b.color) << what;
    return std::make_pair(test::counter(p, "volumes/tbufferReused"), test::counter(p, "volumes/samples"));
  };
  frame(0.0, "frame 0");
  frame(0.1, "frame 1");
  const auto [reused, samples] = frame(0.2, "frame 2");
  EXPECT_GT(reused, 500.0) << "control: the pixels on the actor are kept";
  EXPECT_EQ(samples, 0.0) << "nothing is cast again";
  for (Engine* e : {engine.get(), brute.get()})
    e->registry().view<Camera, Transform>().each([](Entity, Camera&, Transform& t) { t.position += vec3(0.01f, 0.0f, 0.0f); });
  EXPECT_EQ(frame(0.3, "after a camera move").first, 0.0);
  frame(0.4, "stored again");
  EXPECT_GT(frame(0.5, "kept again").first, 500.0);
  engine->registry().view<VolumeActor>().each([](Entity, VolumeActor& a) {
    auto& g = const_cast<VolumeGrid&>(*a.grid);
    for (float& v : g.values()) v = std::min(v, 150.0f);  // the core dims
    g.finalize();
    g.changed();
  });
  brute->registry().view<VolumeActor>().each([](Entity, VolumeActor& a) {
    auto g = std::make_shared<VolumeGrid>(*a.grid);
    for (float& v : g->values()) v = std::min(v, 150.0f);
    g->finalize();
    a.grid = g;
  });
  EXPECT_EQ(frame(0.6, "after an edit of the grid").first, 0.0);
  frame(0.7, "stored after the edit");
  EXPECT_GT(frame(0.8, "kept after the edit").first, 500.0);
  auto plain = test::volumeScene(shellActor());
  for (double t : {0.0, 0.1, 0.2}) {
    Profiler p;
    test::renderFrame(*plain, 64, 48, t, {}, &p);
    EXPECT_EQ(test::counter(p, "volumes/tbufferReused"), 0.0) << "control: off by default";
    EXPECT_GT(test::counter(p, "volumes/samples"), 0.0);
  }
}

// The built-in multimodal scenes: Colin27 (or the phantom) with the
// growing lesion, and Multiball. Each plays under its still camera: frames
// differ as the series play, and from the third frame the T-Buffers keep
// pixels.
TEST(Multimodal, BuiltInScenesPlayUnderAStillCamera) {
  for (const char* name : {"multimodal", "multiball"}) {
    auto registry = makeBuiltinScene(name);
    ASSERT_TRUE(registry.ok()) << name;
    auto engine = createEngine(std::move(*registry));
    FrameImage first;
    double kept = 0.0;
    for (int f = 0; f < 4; ++f) {
      Profiler p;
      const FrameImage image = test::renderFrame(*engine, 64, 48, 1.0 * f + 0.01, {}, &p);
      if (f == 0) first = image;
      if (f >= 2) kept += test::counter(p, "volumes/tbufferReused");
      if (f == 3) {
        EXPECT_FALSE(image.color == first.color) << name << ": the series play";
      }
    }
    EXPECT_GT(kept, 0.0) << name;
  }
}

}  // namespace
}  // namespace nimbus
