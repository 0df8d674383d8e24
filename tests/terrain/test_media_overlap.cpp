// Projected media overlapping other media (medium.h, PixelRay::alone): a
// homogeneous box inside a projected cloud, a volume actor inside projected
// ground fog, a cloud reaching into the fog. In each, the projected modes
// equal the exact-ray modes (tolerances from the measured error), both
// equal an independent reference (the full-resolution cloud lattice, the
// fog as the homogeneous box it is over flat ground), and the pixels where
// media overlap are the only ones asked again (media/overlapRays).
#include <gtest/gtest.h>

#include <bit>
#include <cstdio>
#include <random>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/media_shadows.h"
#include "nimbus/engine/primitives.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/media/transfer_function.h"
#include "nimbus/volumes/erosion.h"
#include "nimbus/volumes/volume_actor.h"
#include "../volumes/volume_test_scene.h"
#include "test_support.h"

namespace nimbus {
namespace {

constexpr int W = 96, H = 64;

struct Shot {
  FrameImage image;
  double overlapRays = 0.0;
  double fogExactPrisms = 0.0, fogExactPrismsSkipped = 0.0;  // exact crossings' prisms, and those skipped
};

Shot render(Registry r) {
  std::unique_ptr<Engine> engine = createEngine(std::move(r));
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  const FrameTime time{0, 0.0, 0.0};
  engine->update(time, profiler);
  engine->prepareView(time, W, H, profiler);
  FrameDescription frame = engine->extract(time, W, H, profiler);
  Shot out;
  Renderer renderer;
  EXPECT_TRUE(renderer.render(frame, out.image, profiler).ok());
  profiler.endFrame();
  out.overlapRays = profiler.lastFrame()->counter("media/overlapRays");
  out.fogExactPrisms = profiler.lastFrame()->counter("fog/exactPrisms");
  out.fogExactPrismsSkipped = profiler.lastFrame()->counter("fog/exactPrismsSkipped");
  return out;
}

using test::Diff;
using test::relative;

void save(const FrameImage& img, const std::string& name) {
  EXPECT_TRUE(writePng(test::outputDir("overlap-" + name) / "image.png", img).ok());
}

HomogeneousMedium glowingBox() {
  HomogeneousMedium m;
  m.sigmaT = 0.02f;
  m.emission = 0.02f * vec3(2.0f, 0.8f, 0.3f);
  return m;
}

// ---------------------------------------------------------------- box in a cloud

Registry boxInCloud(CloudRenderMode mode, float accuracy, bool withBox) {
  CloudTestScene s = makeCloudTestScene(CloudTestCase::Outside, mode);
  Cloud& cloud = s.registry.get<Cloud>(s.cloud);
  cloud.lod.accuracy = accuracy;
  cloud.terminationTransmittance = 0.0f;
  cloud.resolution = ProjectionResolution::Full;  // the projection against exact crossing, pixel for pixel
  if (withBox) {
    const std::shared_ptr<const CloudField> f = cloudTestField();
    // Through the middle of the cloud, longer than it is thick.
    const vec3 centre = f->indexToCloud(0.5f * vec3(f->dims() - 1));
    const Entity box = s.registry.create();
    s.registry.emplace<Transform>(box, Transform{centre, quat(1, 0, 0, 0), vec3(120.0f, 400.0f, 120.0f)});
    s.registry.emplace<HomogeneousMedium>(box, glowingBox());
  }
  return std::move(s.registry);
}

TEST(MediaOverlap, HomogeneousBoxInsideAProjectedCloud) {
  const Shot projected = render(boxInCloud(CloudRenderMode::Projected, 100.0f, true));
  const Shot ray = render(boxInCloud(CloudRenderMode::RayCast, 100.0f, true));
  save(projected.image, "box-in-cloud-projected");
  save(ray.image, "box-in-cloud-exact");
  const Diff d = relative(projected.image, ray.image);
  std::printf("box in cloud: projected vs exact ray: relative RMSE %.2e, max %.2e\n", d.rmse, d.max);
  // Measured 3.3e-7 and 6.5e-6; with one merged segment per medium and
  // pixel (the box composited wholly in front of or behind the cloud),
  // 1.2e-4 and 9.2e-3.
  EXPECT_LT(d.rmse, 1e-6);
  EXPECT_LT(d.max, 2e-5);
  // The independent reference: the full-resolution lattice (a DDA through
  // its cells) with the analytic box. The fully refined mesh is that
  // lattice: crossed exactly it matches to rounding (measured 3.3e-8, 1e-6);
  // projected, to the projection's edge error (5.1e-5, 4.4e-3, as without
  // the box: CloudPaths.ProjectedTetrahedraMatchExactRayIntegration).
  const Shot reference = render(boxInCloud(CloudRenderMode::Reference, 100.0f, true));
  const Shot fineRay = render(boxInCloud(CloudRenderMode::RayCast, 1e9f, true));
  const Shot fineProjected = render(boxInCloud(CloudRenderMode::Projected, 1e9f, true));
  save(reference.image, "box-in-cloud-reference");
  const Diff r = relative(fineRay.image, reference.image), p = relative(fineProjected.image, reference.image);
  std::printf("box in cloud: vs the reference: exact ray RMSE %.2e max %.2e, projected RMSE %.2e max %.2e\n", r.rmse,
              r.max, p.rmse, p.max);
  EXPECT_LT(r.rmse, 1e-7);
  EXPECT_LT(r.max, 2e-6);
  EXPECT_LT(p.rmse, 2e-4);
  EXPECT_LT(p.max, 0.01);
  // Positive controls: the overlapping pixels were asked again, and only
  // there (none without the box); the box changes the picture.
  const Shot bare = render(boxInCloud(CloudRenderMode::Projected, 100.0f, false));
  EXPECT_GT(projected.overlapRays, 100.0);
  EXPECT_LT(projected.overlapRays, 2.0 * W * H);
  EXPECT_EQ(bare.overlapRays, 0.0);
  EXPECT_GT(relative(projected.image, bare.image).max, 0.05);
}

// ---------------------------------------------------------------- fog over flat ground

constexpr float kSlab = 40.0f, kSigma = 0.01f, kExtent = 1280.0f;
const vec3 kFogColor(0.9f, 0.85f, 0.8f);

struct FogScene {
  enum Fog { Projected, Exact, Box } fog = Projected;
  bool actor = false;
  FogProfile profile = FogProfile::Constant;
  float sigma = kSigma;
  std::optional<CloudRenderMode> cloud;
  float cloudAccuracy = 100.0f;
  // Full: the projection against exact crossing, pixel for pixel.
  ProjectionResolution resolution = ProjectionResolution::Full;
};

Registry fogScene(const FogScene& o, vec3 eye, vec3 target, float ground = 0.0f) {
  Registry r;
  const Sky sky = test::addConstantSky(r, vec3(0.2f, 0.25f, 0.3f));
  const Entity land = r.create();
  r.emplace<Transform>(land, Transform{vec3(0.0f, ground, 0.0f), quat(1, 0, 0, 0), vec3(1)});
  Terrain t;
  t.field = std::make_shared<HeightField>(65, kExtent / 64.0f, std::vector<float>(65 * 65, 0.0f));
  t.tileSize = 16;
  r.emplace<Terrain>(land, t);
  if (o.fog == FogScene::Box) {
    // The slab as what it is: a homogeneous box (sigma, emission sigma x colour x light).
    const Entity box = r.create();
    r.emplace<Transform>(box, Transform{vec3(0.0f, ground + 0.5f * kSlab, 0.0f), quat(1, 0, 0, 0),
                                        vec3(kExtent, kSlab, kExtent)});
    HomogeneousMedium m;
    m.sigmaT = kSigma;
    // The fog's light per unit colour: the sky's irradiance on the ground over pi (terrain/module.cpp).
    const SkyModel model(sky.zenithColor, sky.horizonColor, sky.groundColor, sky.intensity, sky.sunGlow, SunLight{});
    m.emission = kSigma * kFogColor * model.irradiance(vec3(0.0f, 1.0f, 0.0f)) * (1.0f / kPi);
    r.emplace<HomogeneousMedium>(box, m);
  } else {
    GroundFog f;
    f.valleyLevel = kSlab;  // terrain-local: over flat ground at 0, a slab
    f.extinction = o.sigma;
    f.profile = o.profile;
    f.bottomColor = f.topColor = kFogColor;
    f.render = o.fog == FogScene::Exact ? FogRender::Exact : FogRender::Projected;
    f.terminationTransmittance = 0.0f;
    f.resolution = o.resolution;
    r.emplace<GroundFog>(land, f);
  }
  if (o.actor) {
    VolumeActor a;
    a.grid = makeSheppLogan(32, 0.1f);
    a.transferFunction = std::make_shared<TransferFunction>(
        transferFunctionPreset("ct-soft-tissue")->rescaled(0.0, 1.0, a.grid->minValue(), a.grid->maxValue()));
    const Entity v = r.create();
    const vec3 e = a.grid->extent();
    r.emplace<Transform>(v, Transform{vec3(0.0f, ground + 15.0f, 0.0f), quat(1, 0, 0, 0),
                                      vec3(20.0f / std::max({e.x, e.y, e.z}))});
    r.emplace<VolumeActor>(v, a);
  }
  if (o.cloud) {
    const Entity c = r.create();
    r.emplace<Transform>(c, Transform{});
    Cloud cloud;
    cloud.field = std::make_shared<CloudField>(*cloudTestField());
    cloud.render = *o.cloud;
    cloud.extinction = 0.03f;
    cloud.lod.accuracy = o.cloudAccuracy;
    cloud.terminationTransmittance = 0.0f;
    cloud.resolution = o.resolution;
    r.emplace<Cloud>(c, std::move(cloud));
  }
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{eye, lookAtRotation(eye, target), vec3(1)});
  r.emplace<Camera>(cam, Camera{50.0f, 0.5f, 50000.0f});
  return r;
}

TEST(MediaOverlap, VolumeActorInsideProjectedFog) {
  // Inside the fog near its top, looking down at the actor in it (so that
  // the density of the linear profile changes along the rays).
  const vec3 eye(0.0f, 36.0f, 50.0f), target(0.0f, 12.0f, 0.0f);
  FogScene o;
  o.actor = true;
  o.fog = FogScene::Projected;
  const Shot projected = render(fogScene(o, eye, target));
  o.fog = FogScene::Exact;
  const Shot exact = render(fogScene(o, eye, target));
  o.fog = FogScene::Box;
  const Shot box = render(fogScene(o, eye, target));
  save(projected.image, "actor-in-fog-projected");
  save(box.image, "actor-in-fog-reference");
  const Diff d = relative(projected.image, exact.image), r = relative(exact.image, box.image);
  std::printf("actor in fog: projected vs exact: RMSE %.2e max %.2e; exact vs homogeneous box: RMSE %.2e max %.2e\n",
              d.rmse, d.max, r.rmse, r.max);
  // Measured 8.8e-8, 6.6e-7 and 1.4e-8, 9.1e-8.
  EXPECT_LT(d.rmse, 3e-7);
  EXPECT_LT(d.max, 2e-6);
  EXPECT_LT(r.rmse, 1e-7);
  EXPECT_LT(r.max, 1e-6);
  // The exact crossings skip the prisms whose box the ray misses, and the
  // image above still equals the box's: the skip took work away (measured
  // 250 k of 376 k prisms).
  std::printf("actor in fog, exact: %.0f prisms considered, %.0f skipped\n", exact.fogExactPrisms,
              exact.fogExactPrismsSkipped);
  EXPECT_GT(exact.fogExactPrismsSkipped, 0.1 * exact.fogExactPrisms);
  EXPECT_LT(exact.fogExactPrismsSkipped, exact.fogExactPrisms);
  // Positive controls: the actor's pixels were asked again; without the
  // actor none are; the actor shows.
  o.fog = FogScene::Projected;
  o.actor = false;
  const Shot fogOnly = render(fogScene(o, eye, target));
  EXPECT_GT(projected.overlapRays, 100.0);
  EXPECT_EQ(fogOnly.overlapRays, 0.0);
  EXPECT_GT(relative(projected.image, fogOnly.image).max, 0.05);
  // The paper's profile (density falling to zero at the top), denser: the
  // fog's variation along the ray is resolved per tetrahedron where it meets
  // the actor. (Measured 6.6e-8, 4.9e-7. One merged fog segment split
  // around this actor measured only 1.2e-7, 1.6e-6: the actor is nearly
  // transparent where the fog varies, so here the overlapRays controls
  // above are what fails when the re-query breaks; the cloud cases below
  // fail on the image too.)
  o.actor = true;
  o.profile = FogProfile::Linear;
  o.sigma = 0.08f;
  const Shot linear = render(fogScene(o, eye, target));
  o.fog = FogScene::Exact;
  const Shot linearExact = render(fogScene(o, eye, target));
  const Diff l = relative(linear.image, linearExact.image);
  std::printf("actor in linear fog: projected vs exact: RMSE %.2e max %.2e\n", l.rmse, l.max);
  EXPECT_LT(l.rmse, 2e-7);
  EXPECT_LT(l.max, 2e-6);
}

// The view of the cloud test field with the fog's top through its lower
// half: the ground under the fog, the eye and the target.
struct CloudInFogView {
  float ground;
  vec3 eye, target;
};
CloudInFogView cloudInFogView() {
  const std::shared_ptr<const CloudField> f = cloudTestField();
  const vec3 lo = f->indexToCloud(vec3(0.0f)), hi = f->indexToCloud(vec3(f->dims() - 1));
  const float ground = std::min(lo.y, hi.y) + 0.4f * std::abs(hi.y - lo.y) - kSlab;
  return {ground, vec3(-520.0f, 260.0f, 560.0f), vec3(0.0f, ground + kSlab, 0.0f)};
}

TEST(MediaOverlap, CloudReachingIntoTheFog) {
  // The cloud test field with the fog's top through its lower half.
  const auto [ground, eye, target] = cloudInFogView();
  FogScene o;
  o.cloud = CloudRenderMode::Projected;
  o.fog = FogScene::Projected;
  const Shot projected = render(fogScene(o, eye, target, ground));
  o.cloud = CloudRenderMode::RayCast;
  o.fog = FogScene::Exact;
  const Shot exact = render(fogScene(o, eye, target, ground));
  // The reference: the lattice and the fog as a box.
  o.cloud = CloudRenderMode::Reference;
  o.fog = FogScene::Box;
  const Shot reference = render(fogScene(o, eye, target, ground));
  o.cloud = CloudRenderMode::RayCast;
  o.cloudAccuracy = 1e9f;
  o.fog = FogScene::Exact;
  const Shot fine = render(fogScene(o, eye, target, ground));
  save(projected.image, "cloud-in-fog-projected");
  save(reference.image, "cloud-in-fog-reference");
  const Diff d = relative(projected.image, exact.image), r = relative(fine.image, reference.image);
  std::printf("cloud in fog: projected vs exact: RMSE %.2e max %.2e; exact (refined) vs reference: RMSE %.2e max %.2e\n",
              d.rmse, d.max, r.rmse, r.max);
  // Measured 7.2e-7, 1.8e-5 and 6.9e-8, 7.0e-7; with one merged segment per
  // medium and pixel (no re-query), 1.2e-4 and 7.0e-3.
  EXPECT_LT(d.rmse, 2e-6);
  EXPECT_LT(d.max, 5e-5);
  EXPECT_LT(r.rmse, 2e-7);
  EXPECT_LT(r.max, 3e-6);
  EXPECT_GT(projected.overlapRays, 100.0);
  // Without the fog the same view asks nothing again.
  o.cloud = CloudRenderMode::Projected;
  o.fog = FogScene::Box;
  Registry noFog = fogScene(o, eye, target, ground);
  std::vector<Entity> boxes;
  noFog.view<HomogeneousMedium>().each([&](Entity e, const HomogeneousMedium&) { boxes.push_back(e); });
  for (Entity e : boxes) noFog.remove<HomogeneousMedium>(e);
  EXPECT_EQ(render(std::move(noFog)).overlapRays, 0.0);
}

// The same at half resolution (the default): the pixels where cloud and fog
// overlap are still asked again and crossed exactly, so the image stays
// close to the exact one; what differs is the upsampling of the rest.
TEST(MediaOverlap, CloudReachingIntoTheFogAtHalfResolution) {
  const auto [ground, eye, target] = cloudInFogView();
  FogScene o;
  o.cloud = CloudRenderMode::Projected;
  o.fog = FogScene::Projected;
  o.resolution = ProjectionResolution::Half;
  const Shot half = render(fogScene(o, eye, target, ground));
  o.resolution = ProjectionResolution::Full;
  const Shot full = render(fogScene(o, eye, target, ground));
  o.cloud = CloudRenderMode::RayCast;
  o.fog = FogScene::Exact;
  const Shot exact = render(fogScene(o, eye, target, ground));
  const Diff h = relative(half.image, exact.image), f = relative(full.image, exact.image);
  std::printf("cloud in fog at half resolution: vs exact RMSE %.2e max %.2e (full: %.2e, %.2e); asked again %.0f "
              "(full %.0f)\n",
              h.rmse, h.max, f.rmse, f.max, half.overlapRays, full.overlapRays);
  // Measured at 96x64 (a 48x32 coarse image): RMSE 1.2e-2 and max 0.16,
  // at the cloud's silhouette against the sky, as without the fog
  // (CloudPaths.ReducedResolutionIsCloseToFullResolution); 1.5x.
  EXPECT_LT(h.rmse, 0.018);
  EXPECT_LT(h.max, 0.24);
  EXPECT_GT(half.overlapRays, 0.8 * full.overlapRays);
}

// Live editing with the other media (paper 002 in an outdoor scene): an
// editable actor standing in projected ground fog under a cloud, shaded on
// the fly, is eroded; the frame equals a fresh actor of the eroded voxels
// in the same scene, bit for bit. Controls: the erosion changed the
// picture, the fog and the cloud change it too, and the pixels where the
// actor meets the fog are asked again (the media interface's overlap).
TEST(MediaOverlap, AnEditableActorInFogUnderACloudErodesAsAFreshActorDoes) {
  const auto [ground, eye, target] = cloudInFogView();
  FogScene o;
  o.actor = true;
  o.cloud = CloudRenderMode::Projected;
  o.fog = FogScene::Projected;
  // The actor as a 160 m monument, its foot in the fog; `grid` replaces its voxels.
  auto scene = [&](const FogScene& options, std::shared_ptr<VolumeGrid> grid, std::optional<std::pair<float, float>> range) {
    Registry r = fogScene(options, eye, target, ground);
    r.view<VolumeActor, Transform>().each([&](Entity, VolumeActor& a, Transform& t) {
      const vec3 e = a.grid->extent();
      t.scale = vec3(160.0f / std::max({e.x, e.y, e.z}));
      t.position = vec3(0.0f, ground + 60.0f, 0.0f);
      a.shading = true;
      a.shadingGradient = ShadingGradient::LiveOpacity;
      if (grid) a.grid = grid, a.valueRange = range;
      else makeEditable(a);
    });
    return r;
  };
  std::unique_ptr<Engine> engine = createEngine(scene(o, nullptr, std::nullopt));
  std::shared_ptr<VolumeEdits> edits;
  std::optional<std::pair<float, float>> range;
  engine->registry().view<VolumeActor>().each([&](Entity, const VolumeActor& a) { edits = a.edits, range = a.valueRange; });
  ASSERT_TRUE(edits);
  Profiler first;
  const FrameImage before = test::renderFrame(*engine, W, H, 0.0, {}, &first);
  EXPECT_GT(test::counter(first, "media/overlapRays"), 10.0) << "the actor meets the fog";
  const vec3 e = edits->grid()->extent();
  for (int i = 0; i < 5; ++i) edits->submit(Burr{vec3(0.1f * e.x, 0.0f, (0.25f - 0.1f * float(i)) * e.z), 0.25f * e.x, 0.05f * e.x, 1.0f});
  Profiler second;
  const FrameImage eroded = test::renderFrame(*engine, W, H, 0.0, {}, &second);
  ASSERT_FALSE(eroded.color == before.color) << "control: the burrs changed the picture";
  EXPECT_GT(test::counter(second, "media/overlapRays"), 10.0);

  const auto fresh = std::make_shared<VolumeGrid>(*edits->grid());
  EXPECT_TRUE(render(scene(o, fresh, range)).image.color == eroded.color)
      << "the eroded actor renders as a fresh actor of its voxels, among fog and cloud";
  FogScene noCloud = o;
  noCloud.cloud.reset();
  EXPECT_FALSE(render(scene(noCloud, fresh, range)).image.color == eroded.color) << "control: the cloud is in the picture";
  FogScene noFog = o;
  noFog.fog = FogScene::Box;
  Registry boxFog = scene(noFog, fresh, range);
  std::vector<Entity> boxes;
  boxFog.view<HomogeneousMedium>().each([&](Entity b, const HomogeneousMedium&) { boxes.push_back(b); });
  for (Entity b : boxes) boxFog.remove<HomogeneousMedium>(b);
  EXPECT_FALSE(render(std::move(boxFog)).image.color == eroded.color) << "control: the fog is in the picture";
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// Sun shadows through ground fog come from its full-resolution layer: over
// flat ground, a constant slab takes exp(-sigma x thickness / sin(elevation))
// from the sunlight at the ground (half of it halfway up), exactly for rays
// and to the map's resolution for the sun-space map, which is kept between
// frames (the layer does not follow the view's C-LOD).
// The projected fog slab over flat ground under a sun, one frame extracted
// (its medium is frame.media[0]).
struct FogSlabFrame {
  vec3 sun = glm::normalize(vec3(0.3f, 0.7f, 0.2f));
  std::unique_ptr<Engine> engine;
  FrameDescription frame;
};

FogSlabFrame fogSlabUnderSun() {
  FogSlabFrame f;
  FogScene o;
  o.fog = FogScene::Projected;
  Registry r = fogScene(o, vec3(0.0f, 300.0f, 600.0f), vec3(0.0f));
  r.emplace<Sun>(r.create(), Sun{f.sun, vec3(1.0f), 2.0f, 0.53f});
  f.engine = createEngine(std::move(r));
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  f.engine->update(FrameTime{}, profiler);
  f.engine->prepareView(FrameTime{}, W, H, profiler);
  f.frame = f.engine->extract(FrameTime{}, W, H, profiler);
  return f;
}

TEST(FogShadows, ConstantSlabMatchesBeerLambertAlongTheSun) {
  const FogSlabFrame slab = fogSlabUnderSun();
  const vec3& sun = slab.sun;
  ASSERT_EQ(slab.frame.media.size(), 1u);
  const Medium& fog = *slab.frame.media[0];
  ASSERT_NE(fog.shadowIdentity().key, 0u);
  const SunShadowMap map = SunShadowMap::build(fog, sun, 128, 16);
  double worstRay = 0.0, worstMap = 0.0;
  for (const vec3& p : {vec3(0.0f, 0.0f, 0.0f), vec3(-200.0f, 0.0f, 150.0f), vec3(100.0f, 20.0f, -50.0f),
                        vec3(0.0f, 39.0f, 0.0f), vec3(50.0f, 60.0f, 0.0f)}) {
    const float inside = std::clamp(kSlab - p.y, 0.0f, kSlab);
    const double expected = double(kSigma) * inside / sun.y;
    float a, b;
    ASSERT_TRUE(intersectAabb(Ray{p, sun}, fog.bounds(), 0.0f, kInfinity, a, b) || inside == 0.0f);
    const double ray = fog.opticalDepth(Ray{p, sun}, 0.0f, kInfinity);
    worstRay = std::max(worstRay, std::abs(ray - expected));
    worstMap = std::max(worstMap, std::abs(double(map.opticalDepth(p)) - expected));
  }
  std::printf("fog slab shadow: optical depth error, rays %.2e, 128^2 x 16 map %.2e (of up to %.3f)\n", worstRay,
              worstMap, double(kSigma) * kSlab / sun.y);
  // Rays: the march's steps are homogeneous and the slab is constant, so
  // only rounding errs (measured 9e-9).
  EXPECT_LT(worstRay, 1e-5);
  // The map: 16 slices over each texel's own stretch of fog, linear between
  // them; the error comes from blending neighbouring texels whose stretches
  // start at other depths (measured 0.0136 of 0.45; with slices over the
  // whole bounds instead, 0.118).
  EXPECT_LT(worstMap, 0.03);
}

// The renderer's packets look their 16 shadow points up 8 at a time
// (SunShadowMap::opticalDepth8): every lane has opticalDepth's bits, on and
// off the map, under the fog, inside it and above it, on maps of 1, 2 and
// 64 texels a side. Controls: the points reach all of those cases.
TEST(FogShadows, EightPointsAtOnceHaveTheOnePointBits) {
  const FogSlabFrame slab = fogSlabUnderSun();
  const vec3& sun = slab.sun;
  ASSERT_EQ(slab.frame.media.size(), 1u);
  const Medium& fog = *slab.frame.media[0];
  {
    const SunShadowMap none;
    alignas(32) float x[8] = {}, out[8];
    for (float& v : out) v = 1.0f;
    none.opticalDepth8(x, x, x, out);
    for (float v : out) EXPECT_EQ(v, 0.0f) << "an empty map shadows nothing";
  }
  for (int resolution : {1, 2, 64}) {
    const SunShadowMap map = SunShadowMap::build(fog, sun, resolution, 16);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> across(-0.75f * kExtent, 0.75f * kExtent), up(-20.0f, 2.0f * kSlab);
    int lanes = 0, mismatches = 0, shadowed = 0, off = 0, underFog = 0, aboveFog = 0;
    for (int batch = 0; batch < 2000; ++batch) {
      alignas(32) float x[8], y[8], z[8], wide[8];
      for (int l = 0; l < 8; ++l) x[l] = across(rng), y[l] = up(rng), z[l] = across(rng);
      map.opticalDepth8(x, y, z, wide);
      for (int l = 0; l < 8; ++l) {
        const vec3 p(x[l], y[l], z[l]);
        const float one = map.opticalDepth(p);
        ++lanes;
        if (std::bit_cast<uint32_t>(one) != std::bit_cast<uint32_t>(wide[l])) ++mismatches;
        if (one > 0.0f) ++shadowed;
        float a, b;
        if (!intersectAabb(Ray{p, sun}, fog.bounds(), 0.0f, kInfinity, a, b)) ++off;
        if (p.y < 0.0f) ++underFog;
        if (p.y > kSlab) ++aboveFog;
      }
    }
    EXPECT_EQ(mismatches, 0) << resolution << " texels: lanes whose bits differ from one point's, of " << lanes;
    EXPECT_GT(shadowed, lanes / 4) << resolution << " texels";
    EXPECT_GT(off, lanes / 10) << resolution << " texels: points whose sun ray misses the fog";
    EXPECT_GT(underFog, lanes / 20);
    EXPECT_GT(aboveFog, lanes / 10);
  }
}

// A time-varying actor among the other media (paper 003's actor through the
// media interface): Movingball in projected ground fog over terrain, under
// a sun casting media shadows, with a sphere mesh in front of part of it.
// Through the T-Buffer every frame equals casting every pixel, bit for
// bit; its shadow on the ground moves with the ball. Controls: the buffer
// kept pixels; with media shadows off, the ground away from the ball stays
// the same from frame to frame.
TEST(MediaOverlap, TimeVaryingActorInFogOverTerrainCastsAMovingShadow) {
  const vec3 eye(0.0f, 110.0f, 120.0f), target(-10.0f, 0.0f, 0.0f);
  const auto series = *makeMovingballSeries(32, 6);
  auto scene = [&](bool temporal) {
    FogScene o;
    o.fog = FogScene::Projected;
    o.sigma = 0.004f;  // thin: the ground and the shadow on it show through
    Registry r = fogScene(o, eye, target);
    r.emplace<Sun>(r.create(), Sun{glm::normalize(vec3(0.5f, 0.6f, 0.2f)), vec3(1.0f), 3.0f, 0.53f});
    VolumeActor a;
    a.transferFunction = std::make_shared<TransferFunction>(
        *TransferFunction::create({{0.0, vec3(1.0f)}, {255.0, vec3(1.0f, 0.8f, 0.6f)}}, {{0.0, 0.0}, {100.0, 0.0}, {200.0, 0.9}, {255.0, 0.9}}));
    a.tableResolution = 64;
    a.temporalBuffer = temporal;
    a.temporalFallback = 1.0f;
    EXPECT_TRUE(playSeries(a, series, 1.0, false));
    const Entity v = r.create();
    r.emplace<Transform>(v, Transform{vec3(0.0f, 20.0f, 0.0f), quat(1, 0, 0, 0), vec3(300.0f)});  // 60 m across, the ball 15 m
    r.emplace<VolumeActor>(v, a);
    const Entity m = r.create();
    r.emplace<Transform>(m, Transform{vec3(8.0f, 30.0f, 30.0f), quat(1, 0, 0, 0), vec3(10.0f)});
    r.emplace<Mesh>(m, Mesh{makeSphereMesh(vec4(0.7f, 0.7f, 0.7f, 1.0f), 32)});
    return createEngine(std::move(r));
  };
  auto frames = [&](Engine& engine, MediaShadows shadows, double* kept) {
    std::vector<FrameImage> out;
    RenderSettings settings;
    settings.mediaShadows = shadows;
    Renderer renderer(settings);
    for (size_t f = 0; f < 6; ++f) {
      const FrameTime time{f, double(f) + 0.01, 0.0};
      Profiler p;
      p.beginFrame(f, time.seconds);
      engine.update(time, p);
      engine.prepareView(time, W, H, p);
      FrameDescription frame = engine.extract(time, W, H, p);
      out.emplace_back();
      EXPECT_TRUE(renderer.render(frame, out.back(), p).ok());
      p.endFrame();
      if (kept) *kept += p.lastFrame()->counter("volumes/tbufferReused");
    }
    return out;
  };
  auto coherent = scene(true), brute = scene(false), unshadowed = scene(false);
  double kept = 0.0;
  const auto c = frames(*coherent, MediaShadows::Exact, &kept);
  const auto b = frames(*brute, MediaShadows::Exact, nullptr);
  const auto off = frames(*unshadowed, MediaShadows::Off, nullptr);
  for (size_t f = 0; f < 6; ++f) EXPECT_TRUE(c[f].color == b[f].color) << "frame " << f;
  EXPECT_GT(kept, 0.0) << "control: the T-Buffer kept pixels";
  save(c[0], "time-varying-frame0");
  save(c[5], "time-varying-frame5");
  // The ground's pixels that change from frame 0 to 5, away from the ball
  // itself (those whose colour without shadows does not change).
  int moved = 0, still = 0;
  for (size_t i = 0; i < c[0].color.size(); ++i) {
    if (off[0].color[i] != off[5].color[i]) continue;  // the ball seen, or the fog in front of it
    ++still;
    moved += glm::length(c[0].color[i] - c[5].color[i]) > 0.01f;
  }
  std::printf("time-varying actor in fog: %d of %d pixels away from the ball changed with its shadow\n", moved, still);
  // Measured 23 (the 15 m ball's shadow covers a few pixels at 96x64);
  // without media shadows it is 0 by construction.
  EXPECT_GT(moved, 12) << "the ball's shadow moved on the ground";
}

}  // namespace
}  // namespace nimbus
