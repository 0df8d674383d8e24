// The same frame renders bit-identically for 1 and 2 threads and any tile
// size (within a ray mode), and across repeated runs.
#include <gtest/gtest.h>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/terrain/terrain.h"
#include "test_support.h"

namespace nimbus {
namespace {

// One engine per case (the default scene's terrain and tables are built
// once); the engine's frame-to-frame caches must not change the picture.
uint64_t renderDigest(Engine& engine, int threads, int tile, RayMode mode, double time) {
  RenderSettings s;
  s.threads = threads;
  s.tileSize = tile;
  s.rayMode = mode;
  return imageDigest(test::renderFrame(engine, 150, 86, time, s));  // sizes not multiples of 4 on purpose
}

TEST(Determinism, BitIdenticalAcrossThreadsAndTiles) {
  for (RayMode mode : {RayMode::Packet, RayMode::Single}) {
    for (double time : {0.0, 9.0}) {  // outside and inside the fog box
      auto engine = createEngine(makeDefaultScene());
      const uint64_t reference = renderDigest(*engine, 1, 32, mode, time);
      for (int threads : {1, 2}) {
        for (int tile : {1, 7, 16, 33, 64, 512}) {
          EXPECT_EQ(renderDigest(*engine, threads, tile, mode, time), reference)
              << "threads " << threads << " tile " << tile << " mode " << (mode == RayMode::Packet ? "packet" : "single")
              << " time " << time;
        }
      }
    }
  }
}

// Fog and clouds rasterised at a quarter of the resolution (coarse sizes
// rounded up from 150x86) and upsampled: still bit-identical on any thread
// count and tile size.
TEST(Determinism, ReducedResolutionMediaAreBitIdentical) {
  for (double time : {0.0, 9.0}) {
    Registry scene = makeDefaultScene();
    int reduced = 0;
    scene.view<GroundFog>().each([&](Entity, GroundFog& f) { f.resolution = ProjectionResolution::Quarter, ++reduced; });
    scene.view<Cloud>().each([&](Entity, Cloud& c) { c.resolution = ProjectionResolution::Quarter, ++reduced; });
    ASSERT_EQ(reduced, 2);
    auto engine = createEngine(std::move(scene));
    const uint64_t reference = renderDigest(*engine, 1, 32, RayMode::Packet, time);
    // Positive control: the same media at full resolution give another image.
    Registry fullScene = makeDefaultScene();
    fullScene.view<GroundFog>().each([&](Entity, GroundFog& f) { f.resolution = ProjectionResolution::Full; });
    fullScene.view<Cloud>().each([&](Entity, Cloud& c) { c.resolution = ProjectionResolution::Full; });
    auto full = createEngine(std::move(fullScene));
    EXPECT_NE(renderDigest(*full, 1, 32, RayMode::Packet, time), reference) << "the quarter-resolution media show";
    for (int threads : {1, 2})
      for (int tile : {1, 16, 33, 512})
        EXPECT_EQ(renderDigest(*engine, threads, tile, RayMode::Packet, time), reference)
            << "threads " << threads << " tile " << tile << " time " << time;
  }
}

// Anti-aliasing renders the whole frame (surfaces, fog, clouds, the head,
// their shadows) once per sample and averages in sample order: still
// bit-identical on any thread count and tile size. Positive control: four
// samples give another image than one, closer to a 64-sample one at the
// edges (the RMSE against it falls).
TEST(Determinism, AntiAliasingIsBitIdenticalAndReducesAliasing) {
  auto engine = createEngine(makeDefaultScene());
  auto render = [&](int spp, int threads, int tile) {
    RenderSettings s;
    s.threads = threads;
    s.tileSize = tile;
    s.samplesPerPixel = spp;
    return test::renderFrame(*engine, 150, 86, 0.0, s);
  };
  const FrameImage four = render(4, 1, 32);
  EXPECT_EQ(imageDigest(render(4, 2, 7)), imageDigest(four));
  EXPECT_EQ(imageDigest(render(4, 2, 64)), imageDigest(four));
  EXPECT_EQ(imageDigest(render(5, 2, 16)), imageDigest(render(5, 1, 33))) << "R2 offsets for a count that is not a square";
  const FrameImage one = render(1, 2, 32), many = render(64, 2, 32);
  EXPECT_NE(imageDigest(one), imageDigest(four));
  auto rmse = [&](const FrameImage& a) {
    double sum = 0.0;
    for (size_t i = 0; i < a.color.size(); ++i) {
      const vec3 d = a.color[i] - many.color[i];
      sum += double(glm::dot(d, d));
    }
    return std::sqrt(sum / double(3 * a.color.size()));
  };
  const double e1 = rmse(one), e4 = rmse(four);
  std::printf("RMSE against 64 samples: 1 sample %.4g, 4 samples %.4g\n", e1, e4);
  EXPECT_LT(e4, 0.5 * e1);  // measured: 0.39 of it (0.0103 against 0.0262)
}

TEST(Determinism, PacketAndSingleRaysAgreeClosely) {
  // Not required to be bit-identical, but the two query paths must see the same scene.
  auto a = createEngine(makeDefaultScene()), b = createEngine(makeDefaultScene());
  RenderSettings packet, single;
  single.rayMode = RayMode::Single;
  const FrameImage pa = test::renderFrame(*a, 96, 54, 2.0, packet);
  const FrameImage pb = test::renderFrame(*b, 96, 54, 2.0, single);
  size_t differing = 0;
  for (size_t i = 0; i < pa.color.size(); ++i)
    if (glm::length(pa.color[i] - pb.color[i]) > 1e-3f) ++differing;
  EXPECT_LE(differing, pa.color.size() / 200) << "pixels that differ between packet and single rays";
}

}  // namespace
}  // namespace nimbus
