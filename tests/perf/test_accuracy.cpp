// The measures of `nimbus accuracy`: image error, resampling, the Pareto
// front; and the knobs each effect exposes.
#include <gtest/gtest.h>

#include <random>

#include "nimbus/content/knobs.h"
#include "nimbus/perf/accuracy.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {
namespace {

FrameImage gradient(int w, int h) {
  FrameImage a;
  a.resize(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) a.at(x, y) = vec3(float(x) / float(w), float(y) / float(h), 0.5f);
  return a;
}

TEST(ImageError, IdenticalShiftedAndNoisy) {
  const FrameImage a = gradient(64, 48);
  ImageError e = imageError(a, a);
  EXPECT_EQ(e.rmse, 0.0);
  EXPECT_EQ(e.maxAbs, 0.0);
  EXPECT_TRUE(std::isinf(e.psnr));
  EXPECT_NEAR(e.ssim, 1.0, 1e-12);
  FrameImage b = a;
  for (vec3& c : b.color) c += vec3(0.1f);
  e = imageError(b, a);
  EXPECT_NEAR(e.rmse, 0.1, 1e-6);
  EXPECT_NEAR(e.maxAbs, 0.1, 1e-6);
  EXPECT_NEAR(e.psnr, 20.0 * std::log10((63.0 / 64.0) / 0.1), 1e-3);  // peak: the reference's brightest channel
  std::mt19937 rng(1);
  std::normal_distribution<float> n(0.0f, 1.0f);
  double previous = 1.0;
  for (float sigma : {0.01f, 0.05f, 0.2f}) {
    FrameImage c = a;
    for (vec3& v : c.color) v += sigma * vec3(n(rng), n(rng), n(rng));
    const ImageError en = imageError(c, a);
    EXPECT_LT(en.ssim, previous) << "SSIM falls as noise grows";
    previous = en.ssim;
    EXPECT_NEAR(en.rmse, sigma, 0.1 * sigma);
  }
}

TEST(ImageError, ResamplingKeepsConstantsAndPlanes) {
  const FrameImage a = gradient(64, 48);
  const FrameImage half = resampleImage(a, 32, 24);
  const FrameImage back = resampleImage(half, 64, 48);
  EXPECT_LT(imageError(back, a).rmse, 0.02) << "a smooth image survives halving and doubling";
  EXPECT_EQ(resampleImage(a, 64, 48).color, a.color);
}

TEST(ParetoFront, KeepsOnlyTheUnbeaten) {
  const std::vector<TradeoffPoint> p = {{10, 0.5}, {20, 0.1}, {15, 0.6}, {30, 0.1}, {40, 0.01}, {5, 0.9}, {25, 0.05}};
  const std::vector<size_t> f = paretoFront(p);
  EXPECT_EQ(f, (std::vector<size_t>{5, 0, 1, 6, 4}));
}

TEST(Knobs, OnlyTheEffectsTheSceneHasAndEachKnobActs) {
  Registry r;
  EXPECT_EQ(sceneKnobs(r).size(), 2u) << "an empty scene has only the image knobs: resolution scale and samples per pixel";
  const Entity e = r.create();
  r.emplace<Cloud>(e, Cloud{});
  std::vector<Knob> k = sceneKnobs(r);
  for (const Knob& x : k)
    EXPECT_TRUE(x.name.rfind("cloud.", 0) == 0 || x.name == "resolutionScale" || x.name == "samplesPerPixel") << x.name;
  RenderConfig config;
  for (const Knob& x : k)
    if (x.name == "cloud.accuracy") x.apply(r, config, 30.0);
  EXPECT_EQ(r.get<Cloud>(e).lod.accuracy, 30.0f);
  r.emplace<Terrain>(e, Terrain{});
  k = sceneKnobs(r);
  bool terrain = false;
  for (const Knob& x : k) {
    EXPECT_NE(std::find(x.values.begin(), x.values.end(), x.defaultValue), x.values.end()) << x.name << ": default swept";
    if (x.name == "terrain.pixelError") {
      terrain = true;
      x.apply(r, config, 0.5);
    }
    if (x.name == "resolutionScale") x.apply(r, config, 0.5);
    if (x.name == "samplesPerPixel") x.apply(r, config, 4);
  }
  EXPECT_TRUE(terrain);
  EXPECT_EQ(r.get<Terrain>(e).pixelError, 0.5f);
  EXPECT_EQ(config.resolutionScale, 0.5f);
  EXPECT_EQ(config.settings.samplesPerPixel, 4);
  applyReference(r, config);
  EXPECT_EQ(r.get<Cloud>(e).render, CloudRenderMode::Reference);
  EXPECT_EQ(config.resolutionScale, 1.0f);
  EXPECT_EQ(config.settings.samplesPerPixel, kReferenceSamplesPerPixel);
}

}  // namespace
}  // namespace nimbus
