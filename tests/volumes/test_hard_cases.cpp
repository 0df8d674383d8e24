// Hard cases for the media, each with no NaN or Inf and a reference within a
// stated tolerance (measured, printed): a camera inside a volume actor,
// volume actors and clouds 200 km from the origin, NaN in a cloud's density.
// (Overlapping heterogeneous media: tests/terrain/test_media_overlap.cpp.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "nimbus/clouds/cloud.h"
#include "nimbus/clouds/module.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "volume_test_scene.h"

namespace nimbus {
namespace {

void expectFinite(const FrameImage& image, const char* what) {
  size_t bad = 0;
  for (const vec3& c : image.color) bad += !(std::isfinite(c.x) && std::isfinite(c.y) && std::isfinite(c.z));
  EXPECT_EQ(bad, 0u) << what << ": non-finite pixels";
}

// Tolerances on the relative RMSE (to the brightest pixel), about 1.5x the
// measured values the tests print:
// - inside the actor, fast path against brute force: 0.0384;
// - the actor 200 km out against the origin: 0.0467. Positions are float:
//   at 200 km they hold 1.6 cm, so camera and actor each move by up to
//   0.8 cm, most of a 2 cm voxel and half a pixel here; the error is the
//   scene representation's, not the renderer's (a camera-relative double
//   position would remove it);
// - the cloud 200 km out (10 m cells): 7.95e-6.
constexpr double kInsideRmse = 0.06, kFarVolumeRmse = 0.07, kFarCloudRmse = 1.2e-5;

bool anyLit(const FrameImage& a, const FrameImage& background) {
  return test::maxAbs(a, background) > 1e-3;
}

VolumeActor headLikeActor() {
  VolumeActor a;
  a.grid = makeSheppLogan(48);
  a.transferFunction = std::make_shared<TransferFunction>(
      transferFunctionPreset("ct-soft-tissue")->rescaled(0, 1, a.grid->minValue(), a.grid->maxValue()));
  a.terminationTransmittance = 0.0f;
  return a;
}

// Moves every transform (the camera's, the media's) by `offset`.
void shiftWorld(Registry& r, const vec3& offset) {
  r.view<Transform>().each([&](Entity, Transform& t) { t.position += offset; });
}

// The camera inside the actor (the 1 m phantom, camera 0.1 m from its
// centre): rays start inside the grid. Fast path against the brute-force
// reference integrator.
TEST(HardCases, CameraInsideAVolumeActor) {
  auto fast = test::volumeScene(headLikeActor(), 0.1f);
  auto reference = test::volumeScene(headLikeActor(), 0.1f);
  reference->registry().context<VolumeRenderOptions>().reference = true;
  const FrameImage a = test::renderFrame(*fast, 48, 48, 0.0), b = test::renderFrame(*reference, 48, 48, 0.0);
  expectFinite(a, "fast");
  expectFinite(b, "reference");
  const test::Diff d = test::relative(a, b);
  std::printf("camera inside a volume actor: relative RMSE %.3g, max %.3g against the reference\n", d.rmse, d.max);
  EXPECT_LT(d.rmse, kInsideRmse);
  // Positive control: the volume is seen (the image is not the sky).
  VolumeActor empty = headLikeActor();
  empty.transferFunction = std::make_shared<TransferFunction>(TransferFunction::create({{0.0, vec3(0.0f)}}, {{0.0, 0.0}}).value());
  auto none = test::volumeScene(empty, 0.1f);
  EXPECT_TRUE(anyLit(a, test::renderFrame(*none, 48, 48, 0.0)));
}

// 200 km from the origin a float holds about 1.6 cm: the 2 cm voxels of the
// 1 m phantom are barely resolved, and the image must still match the same
// scene at the origin to a stated tolerance (measured, printed).
TEST(HardCases, VolumeActor200KmFromTheOrigin) {
  auto home = test::volumeScene(headLikeActor());
  auto far = test::volumeScene(headLikeActor());
  shiftWorld(far->registry(), vec3(200000.0f, 0.0f, -200000.0f));
  const FrameImage a = test::renderFrame(*home, 48, 48, 0.0), b = test::renderFrame(*far, 48, 48, 0.0);
  expectFinite(b, "200 km out");
  const test::Diff d = test::relative(b, a);
  std::printf("volume actor 200 km out: relative RMSE %.3g, max %.3g against the origin\n", d.rmse, d.max);
  EXPECT_LT(d.rmse, kFarVolumeRmse);
}

FrameImage renderCloud(Registry r, int w = 64, int h = 40) {
  Engine engine(std::move(r));
  registerCloudsSystems(engine);
  return test::renderFrame(engine, w, h, 0.0);
}

// The test cumulus (10 m cells) 200 km out: the same picture as at the
// origin to the float precision of the positions.
TEST(HardCases, Cloud200KmFromTheOrigin) {
  CloudTestScene home = makeCloudTestScene(CloudTestCase::Outside);
  CloudTestScene far = makeCloudTestScene(CloudTestCase::Outside);
  shiftWorld(far.registry, vec3(-200000.0f, 0.0f, 200000.0f));
  const FrameImage a = renderCloud(std::move(home.registry)), b = renderCloud(std::move(far.registry));
  expectFinite(b, "200 km out");
  const test::Diff d = test::relative(b, a);
  std::printf("cloud 200 km out: relative RMSE %.3g, max %.3g against the origin\n", d.rmse, d.max);
  EXPECT_LT(d.rmse, kFarCloudRmse);
}

// NaN and infinite densities (a corrupt simulation, a bad VDB) are made
// empty when the field's ranges are updated, and reported: the image is
// finite and equals the one with those cells set to zero.
TEST(HardCases, NanDensityInACloud) {
  CloudTestScene bad = makeCloudTestScene(CloudTestCase::Outside);
  CloudTestScene zero = makeCloudTestScene(CloudTestCase::Outside);
  auto poison = [](CloudTestScene& s, float value) {
    Cloud& c = s.registry.get<Cloud>(s.cloud);
    auto field = std::make_shared<CloudField>(*c.field);
    for (size_t i = 0; i < field->density().size(); i += 97) field->density()[i] = value;
    const size_t replaced = field->updateRanges();
    c.field = field;
    return replaced;
  };
  EXPECT_GT(poison(bad, std::nanf("")), 0u);
  poison(zero, 0.0f);
  const FrameImage a = renderCloud(std::move(bad.registry)), b = renderCloud(std::move(zero.registry));
  expectFinite(a, "NaN density");
  EXPECT_EQ(a.color, b.color);
}

}  // namespace
}  // namespace nimbus
