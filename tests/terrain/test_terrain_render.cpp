// Terrain and ground fog in the renderer: a constant slab of fog against
// exp(-sigma t); the camera inside the fog; the emissive model's order
// independence and its error against the sorted path; fog hidden behind a
// ridge; fog attenuating a volume actor; the screen-space error bound;
// precision far from the origin; Embree tiles kept while unchanged.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "nimbus/content/phantoms.h"
#include "nimbus/content/terrain_sources.h"
#include "nimbus/engine/components.h"
#include "nimbus/terrain/fog_medium.h"
#include "nimbus/terrain/module.h"
#include "nimbus/clouds/module.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/volume_actor.h"
#include "test_support.h"

namespace nimbus {
namespace {

constexpr int W = 96, H = 64;

std::shared_ptr<HeightField> flatField(float height = 0.0f, int n = 65, float spacing = 20.0f) {
  return std::make_shared<HeightField>(n, spacing, std::vector<float>(size_t(n) * size_t(n), height));
}

struct SceneSpec {
  std::shared_ptr<const HeightField> field;
  std::optional<GroundFog> fog;
  vec3 eye{0.0f, 100.0f, 300.0f}, target{0.0f};
  vec3 offset{0.0f};  // where the terrain (and the camera, relative to it) sit in the world
  float pixelError = 1.0f;
  bool sun = true;
  std::optional<VolumeActor> actor;
  vec3 actorPosition{0.0f};
  float actorSize = 1.0f;
};

struct Frame {
  FrameImage image;
  double triangles = 0.0, tilesRebuilt = 0.0;
};

struct Harness {
  std::unique_ptr<Engine> engine;
  std::shared_ptr<TerrainResources> resources;
  Renderer renderer;
  uint64_t frame = 0;

  explicit Harness(const SceneSpec& s) {
    Registry r;
    const Entity cam = r.create();
    r.emplace<Transform>(cam, Transform{s.offset + s.eye, lookAtRotation(s.eye, s.target), vec3(1)});
    r.emplace<Camera>(cam, Camera{50.0f, 0.5f, 50000.0f});
    if (s.sun) r.emplace<Sun>(r.create(), Sun{glm::normalize(vec3(0.4f, 0.8f, 0.3f)), vec3(1.0f), 2.0f, 0.53f});
    test::addConstantSky(r, vec3(0.2f, 0.25f, 0.3f));
    const Entity land = r.create();
    r.emplace<Transform>(land, Transform{s.offset, quat(1, 0, 0, 0), vec3(1)});
    Terrain t;
    t.field = s.field;
    t.pixelError = s.pixelError;
    t.tileSize = 16;
    r.emplace<Terrain>(land, t);
    if (s.fog) r.emplace<GroundFog>(land, *s.fog);
    if (s.actor) {
      const Entity v = r.create();
      const vec3 e = s.actor->grid->extent();
      r.emplace<Transform>(v, Transform{s.offset + s.actorPosition, quat(1, 0, 0, 0),
                                        vec3(s.actorSize / std::max({e.x, e.y, e.z}))});
      r.emplace<VolumeActor>(v, *s.actor);
    }
    engine = std::make_unique<Engine>(std::move(r));
    resources = registerTerrainSystems(*engine);
    registerCloudsSystems(*engine);
    registerVolumesSystems(*engine);
  }
  Frame render() {
    Profiler profiler;
    profiler.beginFrame(frame, 0.0);
    const FrameTime time{frame++, 0.0, 0.0};
    engine->update(time, profiler);
    engine->prepareView(time, W, H, profiler);
    FrameDescription f = engine->extract(time, W, H, profiler);
    Frame out;
    EXPECT_TRUE(renderer.render(f, out.image, profiler).ok());
    profiler.endFrame();
    out.triangles = profiler.lastFrame()->counter("terrain/triangles");
    out.tilesRebuilt = profiler.lastFrame()->counter("terrain/tilesRebuilt");
    return out;
  }
};

FrameImage render(const SceneSpec& s) { return Harness(s).render().image; }

double maxRelDiff(const FrameImage& a, const FrameImage& b) {
  double worst = 0.0, peak = 1e-9;
  for (size_t i = 0; i < a.color.size(); ++i) {
    peak = std::max(peak, double(std::max({b.color[i].x, b.color[i].y, b.color[i].z})));
    const vec3 d = glm::abs(a.color[i] - b.color[i]);
    worst = std::max(worst, double(std::max({d.x, d.y, d.z})));
  }
  return worst / peak;
}

GroundFog slab(float thickness, float sigma, FogRender mode = FogRender::Projected) {
  GroundFog f;
  f.valleyLevel = thickness;  // over flat ground at 0: a slab
  f.extinction = sigma;
  f.profile = FogProfile::Constant;
  f.bottomColor = f.topColor = vec3(0.9f);
  f.render = mode;
  f.terminationTransmittance = 0.0f;
  return f;
}

// The transmittance of the fog along every pixel's ray, read from the
// medium's projection, against exp(-sigma * length inside the slab); the
// fragments it took.
double checkSlab(const vec3& eye, const vec3& target, ProjectionResolution resolution = ProjectionResolution::Full) {
  const float T = 40.0f, sigma = 0.01f;
  SceneSpec s;
  s.field = flatField();
  s.fog = slab(T, sigma);
  s.fog->resolution = resolution;
  s.eye = eye;
  s.target = target;
  Harness h(s);
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  h.engine->prepareView(FrameTime{0, 0.0, 0.0}, W, H, profiler);
  FrameDescription f = h.engine->extract(FrameTime{0, 0.0, 0.0}, W, H, profiler);
  EXPECT_EQ(f.media.size(), 1u);
  auto* fog = f.media.empty() ? nullptr : dynamic_cast<FogMedium*>(f.media[0].get());
  EXPECT_NE(fog, nullptr);
  if (!fog) return 0.0;
  // Surface depth: the flat ground at y = 0 (the terrain's extent is 1280 m; rays that miss see the sky).
  const CameraView& cam = f.camera;
  std::vector<float> depth(size_t(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const Ray r = cam.ray(float(x) + 0.5f, float(y) + 0.5f);
      const float t = r.direction.y < 0.0f ? -r.origin.y / r.direction.y : INFINITY;
      const vec3 p = r.origin + t * r.direction;
      depth[size_t(y) * W + x] = std::abs(p.x) < 630.0f && std::abs(p.z) < 630.0f ? t : INFINITY;
    }
  fog->prepare(cam, depth.data(), nullptr);
  // Reduced resolution: pixels within two coarse pixels of the slab's own
  // silhouette (its far edge against the sky) interpolate coarse pixels
  // whose rays left the slab through its side: the medium's edge, blurred
  // as any reduced medium's edge is; bounded on their own.
  const int factor = int(resolution), reach = factor > 1 ? 2 * factor : 0;
  auto nearSilhouette = [&](int x, int y) {
    for (int v = std::max(0, y - reach); v <= std::min(H - 1, y + reach); ++v)
      for (int u = std::max(0, x - reach); u <= std::min(W - 1, x + reach); ++u)
        if (!std::isfinite(depth[size_t(v) * W + u])) return true;
    return false;
  };
  double worst = 0.0, worstEdge = 0.0;
  int checked = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float ts = depth[size_t(y) * W + x];
      if (!std::isfinite(ts)) continue;
      const Ray r = cam.ray(float(x) + 0.5f, float(y) + 0.5f);
      // Length inside 0 <= y <= T from the near plane to the ground.
      const float tNear = cam.nearT(r.direction);
      const float tTop = r.origin.y > T ? (T - r.origin.y) / r.direction.y : tNear;
      const float length = ts - std::max(tTop, tNear);
      PixelRay pr{r, x, y, true};
      std::vector<MediumSegment> seg;
      fog->segments(pr, 0.0f, ts, seg);
      const float tau = seg.empty() ? 0.0f : seg[0].opticalDepth;
      const double err = std::abs(double(std::exp(-tau)) - std::exp(-double(sigma) * length));
      if (nearSilhouette(x, y)) {
        worstEdge = std::max(worstEdge, err);
        continue;
      }
      if (err > worst && std::getenv("NIMBUS_DEBUG_SLAB")) {
        std::printf("pixel %d %d: tau %g expected %g (length %g, surface %g)\n", x, y, tau, sigma * length, length, ts);
        const ProjectionBuffer& b = fog->data().storage->buffer;
        if (b.factor > 1) {
          const float z = ts * glm::dot(r.direction, b.forward);
          const ProjectionBuffer::Taps tp = b.taps(x, y, z);
          std::printf("  z %g, %d taps\n", z, tp.count);
          for (int k = 0; k < tp.count; ++k) {
            const uint32_t i = tp.index[k];
            std::printf("  tap %u w %g: tau %g near %g far %g surfaceZ %g sigma %g\n", i, tp.weight[k], b.opticalDepth[i],
                        b.tNear[i], b.tFar[i], b.surfaceZ[i], b.endSigma.empty() ? -1.0f : b.endSigma[i]);
          }
        }
      }
      worst = std::max(worst, err);
      ++checked;
    }
  EXPECT_GT(checked, W * H / 4);
  // Reduced: a coarse pixel's optical depth is exact for its own ray, and
  // interpolating between rays is second order in the coarse pixel's size
  // (the length in the slab is not linear in the image). Measured at this
  // 96x64 size, inside and at the silhouette: half 0.0076 and 0.014, a
  // quarter 0.023 and 0.039 (from above; from inside less); about 1.5x that.
  const double inside = factor == 4 ? 0.035 : factor == 2 ? 0.012 : 2e-3;
  EXPECT_LT(worst, inside) << "transmittance against exp(-sigma t), resolution 1/" << factor;
  if (factor > 1) {
    EXPECT_LT(worstEdge, factor == 4 ? 0.06 : 0.022) << "at the slab's silhouette";
  }
  std::printf("slab at 1/%d: worst transmittance error %.3g inside, %.3g at the silhouette, %llu fragments, %llu "
              "pixels crossed\n",
              int(resolution), worst, worstEdge, (unsigned long long)fog->projectionStats().fragments,
              (unsigned long long)fog->upsampleMisses());
  return double(fog->projectionStats().fragments);
}

TEST(GroundFogRender, ConstantSlabMatchesBeerLambertFromAbove) {
  checkSlab(vec3(30.0f, 120.0f, 200.0f), vec3(0.0f, 0.0f, -100.0f));
}

TEST(GroundFogRender, ConstantSlabMatchesBeerLambertFromInside) {
  checkSlab(vec3(10.0f, 15.0f, 250.0f), vec3(0.0f, 5.0f, -200.0f));
}

// Half and a quarter of the resolution: bounds from the interpolation
// between coarse rays (checkSlab), with at most 1.3 / 4 and 1.3 / 16 of the
// fragments (positive control: the coarse projection really took fewer).
TEST(GroundFogRender, ReducedResolutionSlabMatchesBeerLambert) {
  for (const auto& [eye, target] : {std::pair{vec3(30.0f, 120.0f, 200.0f), vec3(0.0f, 0.0f, -100.0f)},
                                    std::pair{vec3(10.0f, 15.0f, 250.0f), vec3(0.0f, 5.0f, -200.0f)}}) {
    const double full = checkSlab(eye, target);
    EXPECT_LT(checkSlab(eye, target, ProjectionResolution::Half), 1.3 * full / 4.0);
    EXPECT_LT(checkSlab(eye, target, ProjectionResolution::Quarter), 1.3 * full / 16.0);
  }
}

TEST(GroundFogRender, EmissiveModelIsOrderIndependentAndCloseToTheSortedPath) {
  // Projected tetrahedra of a rough terrain's fog, in the visibility order and shuffled.
  ProceduralTerrainParams p;
  p.size = 65;
  p.spacing = 20.0f;
  p.height = 300.0f;
  auto field = *makeProceduralTerrain(p);
  SceneSpec s;
  s.field = field;
  GroundFog fog;
  fog.valleyLevel = 90.0f;
  fog.extinction = 0.02f;
  fog.terminationTransmittance = 0.0f;
  fog.render = FogRender::Emissive;
  s.fog = fog;
  s.eye = vec3(0.0f, 250.0f, 700.0f);
  s.target = vec3(0.0f, 0.0f, 0.0f);
  Harness h(s);
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  h.engine->prepareView(FrameTime{0, 0.0, 0.0}, W, H, profiler);
  FrameDescription f = h.engine->extract(FrameTime{0, 0.0, 0.0}, W, H, profiler);
  auto* medium = dynamic_cast<FogMedium*>(f.media.at(0).get());
  ASSERT_NE(medium, nullptr);
  std::vector<Tetrahedron> tets;
  medium->tetrahedra(f.camera.position, tets);
  ASSERT_GT(tets.size(), 100u);
  std::vector<Tetrahedron> shuffled = tets;
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937(5));
  const PreintegrationTable3D& table = *medium->data().table;
  ProjectionBuffer sorted, emissiveA, emissiveB, sortedShuffled;
  projectTetrahedra(f.camera, tets, table, nullptr, sorted);
  projectTetrahedra(f.camera, shuffled, table, nullptr, sortedShuffled);
  projectTetrahedra(f.camera, tets, table, nullptr, emissiveA, 0.0f, nullptr, ProjectionBlend::Emissive);
  projectTetrahedra(f.camera, shuffled, table, nullptr, emissiveB, 0.0f, nullptr, ProjectionBlend::Emissive);
  double orderDiff = 0.0, sortedOrderDiff = 0.0, modelDiff = 0.0, peak = 0.0;
  for (size_t i = 0; i < sorted.color.size(); ++i) {
    peak = std::max(peak, double(sorted.color[i].x));
    orderDiff = std::max(orderDiff, double(std::abs(emissiveA.color[i].x - emissiveB.color[i].x)));
    sortedOrderDiff = std::max(sortedOrderDiff, double(std::abs(sorted.color[i].x - sortedShuffled.color[i].x)));
    modelDiff = std::max(modelDiff, double(std::abs(emissiveA.color[i].x - sorted.color[i].x)));
    EXPECT_NEAR(emissiveA.opticalDepth[i], sorted.opticalDepth[i], 1e-4f * (1.0f + sorted.opticalDepth[i]));
  }
  ASSERT_GT(peak, 0.05);
  RecordProperty("emissive_vs_sorted_max_rel", std::to_string(modelDiff / peak));
  EXPECT_LT(orderDiff / peak, 1e-5) << "the emissive model does not depend on the order";
  EXPECT_GT(sortedOrderDiff / peak, 10.0 * orderDiff / peak + 1e-4) << "the sorted path does (sanity)";
  EXPECT_LT(modelDiff / peak, 0.05) << "fog of two colours: the emissive model's error stays small";
}

// A ridge across the middle (x = 0), fog only behind it (x > 0).
std::shared_ptr<HeightField> ridgeField() {
  const int n = 65;
  std::vector<float> h(size_t(n) * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) h[size_t(j) * n + i] = 150.0f * std::exp(-std::pow((float(i) - 32.0f) / 3.0f, 2.0f));
  return std::make_shared<HeightField>(n, 20.0f, std::move(h));
}

// Fog only beyond a ridge (x >= 160 m), seen from high enough to look over
// the crest into it.
SceneSpec ridgeScene(ProjectionResolution resolution) {
  SceneSpec s;
  s.field = ridgeField();
  GroundFog fog = slab(60.0f, 0.02f);
  std::vector<float> t(65 * 65, 0.0f);
  for (int j = 0; j < 65; ++j)
    for (int i = 40; i < 65; ++i) t[size_t(j) * 65 + i] = 1.0f;
  fog.map = std::make_shared<HeightField>(65, 20.0f, std::move(t));
  fog.mapScale = 60.0f;
  fog.resolution = resolution;
  s.fog = fog;
  s.eye = vec3(-500.0f, 600.0f, 0.0f);
  s.target = vec3(300.0f, 0.0f, 0.0f);
  return s;
}

// Whether pixel (x, y) sees the ridge on the camera's side of its crest
// (x < 0), where no fog may show.
bool seesNearSlope(const CameraView& cam, const FrameImage& image, int x, int y) {
  const size_t i = size_t(y) * W + size_t(x);
  const Ray r = cam.ray(float(x) + 0.5f, float(y) + 0.5f);
  return std::isfinite(image.depth[i]) && (r.origin + image.depth[i] * r.direction).x < 0.0f;
}

TEST(GroundFogRender, FogBehindARidgeIsHidden) {
  SceneSpec s = ridgeScene(ProjectionResolution::Full);
  const FrameImage withFog = render(s);
  s.fog.reset();
  const FrameImage without = render(s);
  if (std::getenv("NIMBUS_DEBUG_RIDGE")) {
    const auto dir = test::outputDir("ridge");
    (void)writePng(dir / "with.png", withFog);
    (void)writePng(dir / "without.png", without);
  }
  CameraView cam;
  cam.position = s.eye;
  cam.rotation = lookAtRotation(s.eye, s.target);
  cam.verticalFovRadians = glm::radians(50.0f);
  cam.width = W;
  cam.height = H;
  int hidden = 0, seen = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + size_t(x);
      const float d = glm::length(withFog.color[i] - without.color[i]);
      if (seesNearSlope(cam, withFog, x, y)) {
        EXPECT_EQ(d, 0.0f) << "pixel " << x << "," << y;
        ++hidden;
      } else if (d > 1e-3f) {
        ++seen;
      }
    }
  EXPECT_GT(hidden, W * H / 10);
  EXPECT_GT(seen, 50) << "the fog does show beyond the ridge";
}

// The same at half and a quarter of the resolution: the coarse pixels along
// the crest hold fog from beyond it, yet no pixel of the near slope takes
// any (depth-aware upsampling, and exact crossing where no coarse pixel saw
// a pixel's surface). Positive control (half): plain bilinear upsampling
// would have lent fog to many of those pixels.
TEST(GroundFogRender, ReducedResolutionFogBehindARidgeIsHidden) {
  for (ProjectionResolution r : {ProjectionResolution::Half, ProjectionResolution::Quarter}) {
    SceneSpec s = ridgeScene(r);
    Harness with(s);
    Profiler profiler;
    profiler.beginFrame(0, 0.0);
    const FrameTime time{0, 0.0, 0.0};
    with.engine->update(time, profiler);
    with.engine->prepareView(time, W, H, profiler);
    FrameDescription f = with.engine->extract(time, W, H, profiler);
    FrameImage withFog;
    ASSERT_TRUE(with.renderer.render(f, withFog, profiler).ok());
    ASSERT_EQ(f.media.size(), 1u);
    const auto* medium = dynamic_cast<const FogMedium*>(f.media[0].get());
    ASSERT_NE(medium, nullptr);
    const ProjectionBuffer& buffer = medium->data().storage->buffer;
    ASSERT_EQ(buffer.factor, int(r));
    s.fog.reset();
    const FrameImage without = render(s);
    const CameraView& cam = f.camera;
    int hidden = 0, seen = 0, bilinearWouldBleed = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const size_t i = size_t(y) * W + size_t(x);
        const float d = glm::length(withFog.color[i] - without.color[i]);
        if (seesNearSlope(cam, withFog, x, y)) {
          EXPECT_EQ(d, 0.0f) << "pixel " << x << "," << y << " at 1/" << int(r);
          ++hidden;
          const vec2 c = buffer.coarsePosition(float(x) + 0.5f, float(y) + 0.5f) - vec2(0.5f);
          bool fogged = false;
          for (int k = 0; k < 4; ++k) {
            const int cx = std::clamp(int(std::floor(c.x)) + (k & 1), 0, buffer.width - 1);
            const int cy = std::clamp(int(std::floor(c.y)) + (k >> 1), 0, buffer.height - 1);
            fogged = fogged || buffer.opticalDepth[size_t(cy) * size_t(buffer.width) + size_t(cx)] > 0.0f;
          }
          bilinearWouldBleed += fogged;
        } else if (d > 1e-3f) {
          ++seen;
        }
      }
    std::printf("ridge at 1/%d: %d hidden pixels, %d with fog in their bilinear footprint, %llu crossed exactly\n",
                int(r), hidden, bilinearWouldBleed, (unsigned long long)medium->upsampleMisses());
    EXPECT_GT(hidden, W * H / 10);
    EXPECT_GT(seen, 50);
    // At a quarter the coarse pixels on the crest take the near slope's
    // depth and hold no fog, so only half shows the control.
    if (r == ProjectionResolution::Half) {
      EXPECT_GT(bilinearWouldBleed, 10);
    }
  }
}

TEST(GroundFogRender, FogInFrontOfAVolumeActorAttenuatesIt) {
  // A band of fog between the camera and the actor (16 <= z <= 40 m): with
  // the fog entirely in front, the actor's contrast against the background
  // falls by the band's transmittance.
  const int n = 65;
  const float spacing = 2.0f, sigma = 0.02f;
  SceneSpec s;
  s.field = flatField(0.0f, n, spacing);
  GroundFog fog = slab(40.0f, sigma);
  std::vector<float> t(size_t(n) * n, 0.0f);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const float z = float(j) * spacing - 64.0f;
      t[size_t(j) * n + i] = z >= 16.0f && z <= 40.0f ? 1.0f : 0.0f;
    }
  fog.map = std::make_shared<HeightField>(n, spacing, std::move(t));
  fog.mapScale = 40.0f;
  s.fog = fog;
  VolumeActor a;
  a.grid = makeSheppLogan(32, 0.1f);
  a.transferFunction = std::make_shared<TransferFunction>(
      transferFunctionPreset("ct-soft-tissue")->rescaled(0.0, 1.0, a.grid->minValue(), a.grid->maxValue()));
  s.actor = a;
  s.actorPosition = vec3(0.0f, 15.0f, 0.0f);
  s.actorSize = 20.0f;
  s.eye = vec3(0.0f, 15.0f, 60.0f);
  s.target = vec3(0.0f, 15.0f, 0.0f);
  auto contrast = [&](bool withFog) {
    SceneSpec u = s;
    if (!withFog) u.fog.reset();
    const FrameImage with = render(u);
    u.actor.reset();
    const FrameImage without = render(u);
    double sum = 0.0;
    for (size_t i = 0; i < with.color.size(); ++i) sum += glm::length(with.color[i] - without.color[i]);
    return sum;
  };
  const double clear = contrast(false), foggy = contrast(true);
  ASSERT_GT(clear, 1.0);
  const double ratio = foggy / clear, expected = std::exp(-sigma * 24.0);  // about 24 m of fog (edges ramp over 2 m)
  RecordProperty("actor_contrast_ratio", std::to_string(ratio));
  EXPECT_NEAR(ratio, expected, 0.05);
}

// A 129^2 procedural terrain (2.6 km) seen from above one corner.
SceneSpec mountainView() {
  ProceduralTerrainParams p;
  p.size = 129;
  p.spacing = 20.0f;
  p.height = 500.0f;
  SceneSpec s;
  s.field = *makeProceduralTerrain(p);
  s.eye = vec3(-900.0f, 600.0f, 1100.0f);
  s.target = vec3(0.0f, 100.0f, 0.0f);
  return s;
}

TEST(TerrainRender, PrecisionFarFromTheOrigin) {
  SceneSpec s = mountainView();
  const FrameImage near = render(s);
  s.offset = vec3(20000.0f, 0.0f, -15000.0f);
  const FrameImage far = render(s);
  s.offset = vec3(200000.0f, 0.0f, 0.0f);
  const FrameImage veryFar = render(s);
  double rms = 0.0, rmsVeryFar = 0.0, mean = 0.0;
  for (size_t i = 0; i < near.color.size(); ++i) {
    rms += glm::dot(near.color[i] - far.color[i], near.color[i] - far.color[i]) / 3.0;
    rmsVeryFar += glm::dot(near.color[i] - veryFar.color[i], near.color[i] - veryFar.color[i]) / 3.0;
    mean += (near.color[i].x + near.color[i].y + near.color[i].z) / 3.0;
  }
  rms = std::sqrt(rms / double(near.color.size()));
  rmsVeryFar = std::sqrt(rmsVeryFar / double(near.color.size()));
  mean /= double(near.color.size());
  RecordProperty("rmse_rel_25km", std::to_string(rms / mean));
  RecordProperty("rmse_rel_200km", std::to_string(rmsVeryFar / mean));
  EXPECT_LT(rms / mean, 0.01) << "25 km from the origin";
  EXPECT_LT(rmsVeryFar / mean, 0.03) << "200 km from the origin";
}

TEST(TerrainRender, UnchangedTilesKeepTheirMeshes) {
  SceneSpec s = mountainView();
  Harness h(s);
  const Frame first = h.render();
  const Frame second = h.render();
  EXPECT_GT(first.tilesRebuilt, 0.0);
  EXPECT_EQ(second.tilesRebuilt, 0.0) << "same camera: every tile is kept";
  EXPECT_EQ(maxRelDiff(first.image, second.image), 0.0);
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// Simulate only what the scene calls for: no terrain, no terrain work or
// memory; terrain without fog, no fog medium or table; removing the terrain
// frees its state.
TEST(TerrainResources, AbsentEffectsCostNothing) {
  SceneSpec s = mountainView();
  Harness h(s);
  auto frameProfile = [&]() {
    Profiler profiler;
    profiler.beginFrame(0, 0.0);
    h.engine->prepareView(FrameTime{0, 0.0, 0.0}, W, H, profiler);
    FrameDescription f = h.engine->extract(FrameTime{0, 0.0, 0.0}, W, H, profiler);
    profiler.endFrame();
    return std::make_pair(*profiler.lastFrame(), f.media.size());
  };
  auto [withTerrain, media] = frameProfile();
  EXPECT_NE(withTerrain.find("view/terrainRefine"), nullptr);
  EXPECT_EQ(media, 0u) << "no fog medium without a GroundFog";
  EXPECT_EQ(h.resources->terrains(), 1u);
  const size_t held = h.resources->bytesHeld();
  EXPECT_GT(held, 129u * 129u * 6u * sizeof(float));
  EXPECT_LT(held, 20u << 20) << "no fog table or buffers";
  // Remove the terrain: the next frames do no terrain work and hold nothing.
  std::vector<Entity> terrains;
  h.engine->registry().view<Terrain>().each([&](Entity e, Terrain&) { terrains.push_back(e); });
  for (Entity e : terrains) h.engine->registry().remove<Terrain>(e);
  frameProfile();
  auto [without, media2] = frameProfile();
  EXPECT_EQ(without.find("view/terrainRefine"), nullptr);
  EXPECT_EQ(without.counter("terrain/triangles", -1.0), -1.0);
  EXPECT_EQ(media2, 0u);
  EXPECT_EQ(h.resources->terrains(), 0u);
  EXPECT_EQ(h.resources->bytesHeld(), 0u);
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// The one-way frame (engine.h): the view phase refines and builds; extract
// only reads, so extracting twice gives the same frame and changes no
// state; a moved camera changes the frame only after prepareView; frames of
// alternate parity get their own fog projection storage (two in flight);
// extract without prepareView at its size is refused.
TEST(ViewPhase, ExtractOnlyReadsWhatTheViewPrepared) {
  SceneSpec s = mountainView();
  GroundFog fog;
  fog.valleyLevel = 150.0f;
  s.fog = fog;
  Harness h(s);
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  const FrameTime t0{0, 0.0, 0.0}, t1{1, 0.0, 0.0};
  h.engine->update(t0, profiler);
  h.engine->prepareView(t0, W, H, profiler);
  const size_t held = h.resources->bytesHeld();
  auto fogOf = [](const FrameDescription& f) -> const FogMedium* {
    for (const auto& m : f.media)
      if (const auto* fm = dynamic_cast<const FogMedium*>(m.get())) return fm;
    return nullptr;
  };
  const FrameDescription a = h.engine->extract(t0, W, H, profiler);
  const FrameDescription b = h.engine->extract(t0, W, H, profiler);
  ASSERT_GT(a.meshes.size(), 0u);
  ASSERT_EQ(a.meshes.size(), b.meshes.size());
  for (size_t i = 0; i < a.meshes.size(); ++i) EXPECT_EQ(a.meshes[i].asset, b.meshes[i].asset);
  ASSERT_TRUE(fogOf(a) && fogOf(b));
  EXPECT_EQ(fogOf(a)->data().prisms.size(), fogOf(b)->data().prisms.size());
  EXPECT_EQ(h.resources->bytesHeld(), held);
  // Two frames in flight: alternate frames use different projection storage.
  const FrameDescription next = h.engine->extract(t1, W, H, profiler);
  EXPECT_NE(fogOf(a)->data().storage, fogOf(next)->data().storage);
  EXPECT_EQ(fogOf(a)->data().storage, fogOf(b)->data().storage);
  // Positive control: the camera moves far; the frame follows only after the view phase.
  h.engine->registry().view<Camera, Transform>().each([&](Entity, Camera&, Transform& tr) {
    tr.position += vec3(1500.0f, -300.0f, -1500.0f);
  });
  const FrameDescription stale = h.engine->extract(t0, W, H, profiler);
  EXPECT_EQ(stale.meshes.size(), a.meshes.size());
  h.engine->prepareView(t0, W, H, profiler);
  const FrameDescription moved = h.engine->extract(t0, W, H, profiler);
  bool differs = moved.meshes.size() != a.meshes.size();
  for (size_t i = 0; !differs && i < a.meshes.size(); ++i) differs = moved.meshes[i].asset != a.meshes[i].asset;
  EXPECT_TRUE(differs);
  // After an update, extract needs the view prepared again.
  h.engine->update(t1, profiler);
  EXPECT_DEATH((void)h.engine->extract(t1, W, H, profiler), "without prepareView");
  profiler.endFrame();
}

}  // namespace
}  // namespace nimbus
