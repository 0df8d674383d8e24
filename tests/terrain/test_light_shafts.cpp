// Sunlight inside media (sun_visibility.h, RenderSettings::lightShafts): a
// plate's shadow in a constant fog slab (a light shaft's edge) and a
// homogeneous box's shadow on the fog under it, each against an
// independent integral of the fog's light along every pixel's ray with the
// analytic visibility (the plate's footprint along the sun, Beer-Lambert
// through the box); a cloud under a plate lit by its ambient share alone;
// the knob off removes them; lit media with nothing that can shadow them
// do no sunlight work (absent effects cost nothing); the surfaces' map kept
// between frames gives the frame rendered alone.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <cstring>
#include <functional>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/primitives.h"
#include "nimbus/media/tetrahedra.h"
#include "nimbus/terrain/fog_medium.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/clouds/cloud_medium.h"
#include "test_support.h"

namespace nimbus {
namespace {

constexpr int W = 96, H = 64;
constexpr float kSlab = 40.0f, kSigma = 0.01f, kExtent = 1280.0f;
const vec3 kFogColor(0.9f, 0.85f, 0.8f);
const vec3 kSun = glm::normalize(vec3(0.35f, 1.0f, 0.2f));
constexpr float kSunIntensity = 3.0f;
// The plate: 1.6 km x 1.6 km at 400 m, its +x edge at x = 0.
constexpr float kPlateHeight = 400.0f, kPlateEdge = 0.0f, kPlateSize = 1600.0f;
// The box: 300 m x 50 m x 300 m over the fog's middle, 100 m up.
const Aabb kBox{vec3(-150.0f, 100.0f, -150.0f), vec3(150.0f, 150.0f, 150.0f)};
constexpr float kBoxSigma = 0.02f;
const vec3 kEye(-40.0f, 150.0f, 260.0f), kTarget(0.0f, 0.0f, 0.0f);

enum class Caster { None, Plate, Box };

struct FogShot {
  FrameImage image;
  FrameProfile profile;
  CameraView camera;
  bool shadowedSun = false;
};

// Keeps the SunVisibility the renderer hands a lit medium, for a test to ask.
class SunProbe final : public Medium {
 public:
  SunProbe(const Aabb& box, std::shared_ptr<const SunVisibility>* slot) : box_(box), slot_(slot) {}
  std::string_view kind() const override { return "sunProbe"; }
  Aabb bounds() const override { return box_; }
  bool receivesSunLight() const override { return true; }
  bool castsShadows() const override { return false; }
  void prepare(const CameraView&, const float*, const std::shared_ptr<const SunVisibility>& sun) override {
    *slot_ = sun;
  }
  void segments(const PixelRay&, float, float, std::vector<MediumSegment>&) const override {}

 private:
  Aabb box_;
  std::shared_ptr<const SunVisibility>* slot_;
};

// With `ask`, the frame's SunVisibility and its fog, after the render.
using AskSun = std::function<void(const SunVisibility&, const Medium& fog)>;

FogShot renderFog(Caster caster, bool exactFog, LightShafts mode, int mapResolution = 512, const AskSun& ask = {}) {
  Registry r;
  r.emplace<Sun>(r.create(), Sun{kSun, vec3(1.0f), kSunIntensity, 0.53f});
  test::addConstantSky(r, vec3(0.2f, 0.25f, 0.3f));
  const Entity land = r.create();
  r.emplace<Transform>(land, Transform{vec3(0.0f), quat(1, 0, 0, 0), vec3(1)});
  Terrain t;
  t.field = std::make_shared<HeightField>(65, kExtent / 64.0f, std::vector<float>(65 * 65, 0.0f));
  t.tileSize = 16;
  r.emplace<Terrain>(land, t);
  GroundFog f;
  f.valleyLevel = kSlab;
  f.extinction = kSigma;
  f.profile = FogProfile::Constant;
  f.bottomColor = f.topColor = kFogColor;
  f.render = exactFog ? FogRender::Exact : FogRender::Projected;
  f.terminationTransmittance = 0.0f;
  // Full: the shadow's edge pixel for pixel (at half resolution it is
  // blurred over a coarse pixel: the plate's edge errs by 0.43 at most).
  f.resolution = ProjectionResolution::Full;
  r.emplace<GroundFog>(land, f);
  if (caster == Caster::Plate) {
    const Entity plate = r.create();
    r.emplace<Transform>(plate, Transform{vec3(kPlateEdge - 0.5f * kPlateSize, kPlateHeight, 0.0f), quat(1, 0, 0, 0),
                                          vec3(kPlateSize, 1.0f, kPlateSize)});
    r.emplace<Mesh>(plate, Mesh{makePlaneMesh(vec4(0.5f, 0.5f, 0.5f, 1.0f))});
  } else if (caster == Caster::Box) {
    const Entity box = r.create();
    r.emplace<Transform>(box, Transform{kBox.center(), quat(1, 0, 0, 0), kBox.extent()});
    HomogeneousMedium m;
    m.sigmaT = kBoxSigma;
    m.emission = vec3(0.0f);
    r.emplace<HomogeneousMedium>(box, m);
  }
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{kEye, lookAtRotation(kEye, kTarget), vec3(1)});
  r.emplace<Camera>(cam, Camera{50.0f, 0.5f, 50000.0f});
  std::unique_ptr<Engine> engine = createEngine(std::move(r));
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  engine->update(FrameTime{}, profiler);
  engine->prepareView(FrameTime{}, W, H, profiler);
  FrameDescription frame = engine->extract(FrameTime{}, W, H, profiler);
  FogShot out;
  out.camera = frame.camera;
  RenderSettings settings;
  settings.lightShafts = mode;
  settings.lightShaftMapResolution = mapResolution;
  Renderer renderer(settings);
  std::shared_ptr<const SunVisibility> sun;
  if (ask) frame.media.push_back(std::make_unique<SunProbe>(Aabb{vec3(-0.5f * kExtent, 0.0f, -0.5f * kExtent),
                                                                 vec3(0.5f * kExtent, kSlab, 0.5f * kExtent)},
                                                            &sun));
  EXPECT_TRUE(renderer.render(frame, out.image, profiler).ok());
  for (const auto& m : frame.media)
    if (const auto* fog = dynamic_cast<const FogMedium*>(m.get())) {
      out.shadowedSun = fog->shadowedSun();
      if (ask) {
        EXPECT_TRUE(sun) << "the probe was handed no SunVisibility";
        if (sun) ask(*sun, *fog);
      }
    }
  profiler.endFrame();
  out.profile = *profiler.lastFrame();
  return out;
}

// The sun's share at p with the analytic caster (1 without).
float analyticVisibility(Caster caster, const vec3& p) {
  if (caster == Caster::Plate) {
    const float t = (kPlateHeight - p.y) / kSun.y;
    const vec3 q = p + t * kSun;
    const bool under = t > 0.0f && q.x >= kPlateEdge - kPlateSize && q.x <= kPlateEdge &&
                       std::abs(q.z) <= 0.5f * kPlateSize;
    return under ? 0.0f : 1.0f;
  }
  if (caster == Caster::Box) {
    float a, b;
    if (!intersectAabb(Ray{p, kSun}, kBox, 0.0f, kInfinity, a, b)) return 1.0f;
    return float(std::exp(-double(kBoxSigma) * double(b - a)));
  }
  return 1.0f;
}

// What the caster takes from each pixel's fog light, by an independent
// march (5 cm steps) of the slab: -int sigma c L_sun (1 - v(p)) T dt over
// the fog between the eye and the ground, T from the fog's top. The fog's
// light per unit colour is the sun's irradiance on the ground over pi
// (terrain/module.cpp), the sky's part being the same with and without.
std::vector<vec3> referenceDelta(Caster caster, const CameraView& cam) {
  std::vector<vec3> out(size_t(W) * H, vec3(0.0f));
  const vec3 sunLight = vec3(kSunIntensity) * (kSun.y / kPi);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const Ray ray = cam.ray(float(x) + 0.5f, float(y) + 0.5f);
      if (!(ray.direction.y < 0.0f)) continue;
      const float tTop = (kSlab - ray.origin.y) / ray.direction.y, tGround = -ray.origin.y / ray.direction.y;
      const double dt = 0.05;
      const int n = int(std::ceil((tGround - tTop) / dt));
      double T = 1.0;
      dvec3 lost(0.0);
      for (int i = 0; i < n; ++i) {
        const double a = tTop + i * dt, b = std::min(double(tGround), a + dt);
        const vec3 p = ray.origin + float(0.5 * (a + b)) * ray.direction;
        if (std::max(std::abs(p.x), std::abs(p.z)) > 0.5f * kExtent) continue;  // the fog covers the terrain only
        const double step = b - a;
        lost += dvec3(kFogColor * sunLight) * (double(kSigma) * step * T * (1.0 - analyticVisibility(caster, p)));
        T *= std::exp(-double(kSigma) * step);
      }
      // The box also stands in front of some of the fog it shadows.
      float a0, b0;
      const double inFront = caster == Caster::Box && intersectAabb(ray, kBox, 0.0f, tTop, a0, b0) ? b0 - a0 : 0.0;
      out[size_t(y) * W + size_t(x)] = -vec3(lost * std::exp(-double(kBoxSigma) * inFront));
    }
  return out;
}

struct DeltaError {
  double maxError, rmsError, peak;
  int shadowedPixels;
};

// (with - without) against the reference delta, relative to the largest
// reference delta.
DeltaError compare(const FogShot& with, const FogShot& without, const std::vector<vec3>& ref) {
  double peak = 0.0, worst = 0.0, sum = 0.0;
  int shadowed = 0;
  for (const vec3& d : ref) peak = std::max(peak, double(glm::length(d)));
  for (size_t i = 0; i < ref.size(); ++i) {
    const vec3 d = with.image.color[i] - without.image.color[i];
    const double e = glm::length(d - ref[i]);
    worst = std::max(worst, e);
    sum += e * e;
    shadowed += glm::length(ref[i]) > 0.5 * peak ? 1 : 0;
  }
  return DeltaError{worst / peak, std::sqrt(sum / double(ref.size())) / peak, peak, shadowed};
}

TEST(LightShafts, PlateShadowInFogMatchesTheIndependentIntegral) {
  const FogShot exactOn = renderFog(Caster::Plate, true, LightShafts::Exact);
  const FogShot exactOff = renderFog(Caster::Plate, true, LightShafts::Off);
  const FogShot coarseOn = renderFog(Caster::Plate, false, LightShafts::Coarse);
  const FogShot fineOn = renderFog(Caster::Plate, false, LightShafts::Fine);
  const FogShot coarseOff = renderFog(Caster::Plate, false, LightShafts::Off);
  const std::vector<vec3> ref = referenceDelta(Caster::Plate, exactOn.camera);
  EXPECT_TRUE(writePng(test::outputDir("light-shafts-plate") / "exact.png", exactOn.image).ok());
  EXPECT_TRUE(writePng(test::outputDir("light-shafts-plate") / "coarse.png", coarseOn.image).ok());
  const DeltaError e = compare(exactOn, exactOff, ref), c = compare(coarseOn, coarseOff, ref),
                   f = compare(fineOn, coarseOff, ref);
  std::printf("plate in fog: the shaft's delta (peak %.4f, %d pixels over half of it): exact rays max %.2e rms %.2e; "
              "coarse (512^2 map at the prisms' vertices) max %.2e rms %.2e; fine (the map, <= 4 samples a fragment) "
              "max %.2e rms %.2e\n",
              e.peak, e.shadowedPixels, e.maxError, e.rmsError, c.maxError, c.rmsError, f.maxError, f.rmsError);
  // The positive control: the shadow takes a real share from the picture.
  EXPECT_GT(e.shadowedPixels, W * H / 10);
  EXPECT_TRUE(exactOn.shadowedSun && coarseOn.shadowedSun);
  // Exact: pieces of half a terrain sample (10 m), each lit at its middle;
  // pieces crossing the shaft's edge err (measured max 0.041, rms 0.0029
  // of the peak).
  EXPECT_LT(e.maxError, 0.06);
  EXPECT_LT(e.rmsError, 0.005);
  // Fine: a 2.5 m map texel and up to 4 samples along each fragment (the
  // flat ground's tetrahedra are long) blur the edge a little more
  // (measured max 0.053, rms 0.0050).
  EXPECT_LT(f.maxError, 0.08);
  EXPECT_LT(f.rmsError, 0.008);
  // Coarse: the sun at the prisms' vertices, linear in between where they
  // agree, asked along the fragments of the tetrahedra the shaft's edge
  // crosses: as close as fine here (measured max 0.053, rms 0.0050; with
  // the vertices alone, 0.51 and 0.034 over these large flat-ground prisms).
  EXPECT_LT(c.maxError, 0.08);
  EXPECT_LT(c.rmsError, 0.008);
  // The positive control: coarse asked for far fewer fragments than fine.
  const double askedCoarse = coarseOn.profile.counter("fog/sunSampledFragments", -1.0);
  const double askedFine = fineOn.profile.counter("fog/sunSampledFragments", -1.0);
  const double fragments = fineOn.profile.counter("fog/fragments", -1.0);
  std::printf("plate in fog: fragments that asked the sun: coarse %.0f, fine %.0f of %.0f\n", askedCoarse, askedFine,
              fragments);
  EXPECT_GT(askedCoarse, 0.0);
  EXPECT_LT(askedCoarse, 0.5 * askedFine);
  EXPECT_EQ(askedFine, fragments);
}

// The 8-wide sun queries the fog's fragments use give exactly the bits of
// one scalar query per lane: the surface map (the plate's shadow edge) and
// another medium's map (the box's optical depth), any set of lanes, and the
// mean along a fragment (ProjectionLight::meanVisibility8).
TEST(LightShafts, EightWideSunQueriesHaveTheScalarBits) {
  for (const Caster caster : {Caster::Plate, Caster::Box}) {
    int dark = 0, partial = 0, lit = 0;
    auto ask = [&](const SunVisibility& sun, const Medium& fog) {
      std::mt19937 rng(11);
      std::uniform_real_distribution<float> across(-0.5f * kExtent, 0.5f * kExtent), up(0.0f, kSlab);
      std::uniform_real_distribution<float> nearEdge(kPlateEdge - 60.0f, kPlateEdge + 60.0f);
      for (int batch = 0; batch < 4000; ++batch) {
        float x[8], y[8], z[8], wide[8], dx[8], dy[8], dz[8], t[8], length[8];
        for (int k = 0; k < 8; ++k) {
          // Half the points near the shaft's edge (the plate's shadow on the fog), half anywhere.
          x[k] = k % 2 ? nearEdge(rng) : across(rng);
          y[k] = up(rng);
          z[k] = across(rng);
          wide[k] = -1.0f;
          const vec3 d = glm::normalize(vec3(across(rng), -up(rng), across(rng)));
          dx[k] = d.x, dy[k] = d.y, dz[k] = d.z;
          t[k] = 0.5f * up(rng);
          length[k] = 4.0f * up(rng);
        }
        const unsigned lanes = batch % 5 == 0 ? 0xa5u : 0xffu;
        const Medium* self = batch % 2 ? &fog : nullptr;
        sun.visibility8(x, y, z, lanes, self, wide);
        for (int k = 0; k < 8; ++k) {
          if (!((lanes >> k) & 1u)) {
            ASSERT_EQ(wide[k], -1.0f) << "lane " << k << " was not asked";
            continue;
          }
          const float one = sun.visibility(vec3(x[k], y[k], z[k]), self);
          ASSERT_EQ(std::memcmp(&one, &wide[k], sizeof(float)), 0)
              << "at " << x[k] << " " << y[k] << " " << z[k] << ": " << one << " against " << wide[k];
          (one == 0.0f ? dark : one == 1.0f ? lit : partial) += 1;
        }
        ProjectionLight light;
        light.sun = &sun;
        light.self = &fog;
        light.spacing = 10.0f;
        light.maxSamples = 4;
        float mean[8] = {};
        light.meanVisibility8(kEye, dx, dy, dz, t, length, lanes, mean);
        for (unsigned m = lanes; m != 0; m &= m - 1) {
          const int k = __builtin_ctz(m);
          const float one = light.meanVisibility(Ray{kEye, vec3(dx[k], dy[k], dz[k])}, t[k], length[k]);
          ASSERT_EQ(std::memcmp(&one, &mean[k], sizeof(float)), 0) << "lane " << k << ": " << one << " against " << mean[k];
        }
      }
    };
    renderFog(caster, false, LightShafts::Fine, 512, ask);
    std::printf("%s: sun queries dark %d, partial %d, lit %d\n", caster == Caster::Plate ? "plate" : "box", dark,
                partial, lit);
    // The positive control: the queries met the shadow, its edge (the
    // filter's or the box's optical depth) and open sun.
    EXPECT_GT(partial, 100);
    EXPECT_GT(lit, 100);
    if (caster == Caster::Plate) {
      EXPECT_GT(dark, 100);
    }
  }
}

TEST(LightShafts, BoxShadowOnTheFogMatchesBeerLambert) {
  const FogShot exactOn = renderFog(Caster::Box, true, LightShafts::Exact);
  const FogShot exactOff = renderFog(Caster::Box, true, LightShafts::Off);
  const FogShot coarseOn = renderFog(Caster::Box, false, LightShafts::Coarse);
  const FogShot fineOn = renderFog(Caster::Box, false, LightShafts::Fine);
  const FogShot coarseOff = renderFog(Caster::Box, false, LightShafts::Off);
  const std::vector<vec3> ref = referenceDelta(Caster::Box, exactOn.camera);
  const DeltaError e = compare(exactOn, exactOff, ref), c = compare(coarseOn, coarseOff, ref),
                   f = compare(fineOn, coarseOff, ref);
  std::printf("box over fog: the shadow's delta (peak %.4f, %d pixels over half of it): exact max %.2e rms %.2e; "
              "the box's 128^2 x 16 map at the prisms' vertices (coarse) max %.2e rms %.2e, along the rays (fine) "
              "max %.2e rms %.2e\n",
              e.peak, e.shadowedPixels, e.maxError, e.rmsError, c.maxError, c.rmsError, f.maxError, f.rmsError);
  EXPECT_GT(e.shadowedPixels, 50);
  // Measured: exact max 0.0094 rms 0.0012 (the box's edge inside a
  // piece); fine max 0.021 rms 0.0022 (the map); coarse max 0.039 rms
  // 0.0025 (interpolated where the vertices agree to 0.01; with the
  // vertices alone 0.12 and 0.024).
  EXPECT_LT(e.maxError, 0.015);
  EXPECT_LT(e.rmsError, 0.002);
  EXPECT_LT(f.maxError, 0.03);
  EXPECT_LT(f.rmsError, 0.0035);
  EXPECT_LT(c.maxError, 0.055);
  EXPECT_LT(c.rmsError, 0.0035);
}

// Nothing between the fog and the sun but the flat ground under it: the fog
// still asks (the ground may shadow it), a fog alone with no surface in
// the frame cannot be shadowed and no sunlight work is done.
TEST(LightShafts, OffRemovesThemAndNothingToCastNoWork) {
  const FogShot off = renderFog(Caster::Plate, false, LightShafts::Off);
  EXPECT_FALSE(off.shadowedSun);
  EXPECT_FALSE(off.profile.find("render/media/sunLight") != nullptr);
  const FogShot coarse = renderFog(Caster::Plate, false, LightShafts::Coarse);
  EXPECT_NE(coarse.profile.find("render/media/sunLight"), nullptr);
  EXPECT_GT(coarse.profile.counter("shadows/surfaceMapBytes"), 0.0);
  // A lit medium alone (a cloud in sunlight; no surfaces, no other medium).
  CloudTestScene s = makeCloudTestScene(CloudTestCase::Outside);
  std::unique_ptr<Engine> engine = createEngine(std::move(s.registry));
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  engine->update(FrameTime{}, profiler);
  engine->prepareView(FrameTime{}, W, H, profiler);
  FrameDescription frame = engine->extract(FrameTime{}, W, H, profiler);
  FrameImage image;
  Renderer renderer;
  ASSERT_TRUE(renderer.render(frame, image, profiler).ok());
  profiler.endFrame();
  EXPECT_EQ(profiler.lastFrame()->find("render/media/sunLight"), nullptr);
  EXPECT_EQ(profiler.lastFrame()->find("render/media/shadowMaps"), nullptr);
}

// The surfaces' sun-space map is kept while the surfaces, the sun and the
// lit media's region stay: a frame after another is the frame rendered
// alone, bit for bit, and a moved box builds the map again. (A cloud with a
// box inside: a terrain refines other tiles when the camera moves.)
TEST(LightShafts, SurfaceMapIsKeptWhileTheSurfacesStay) {
  struct Shot {
    uint64_t digest = 0;
    double kept = 0.0;
  };
  auto shoot = [](Engine& engine, Renderer& renderer, uint64_t index) {
    Profiler profiler;
    profiler.beginFrame(index, 0.0);
    const FrameTime time{index, 0.0, 0.0};
    engine.update(time, profiler);
    engine.prepareView(time, W, H, profiler);
    FrameDescription frame = engine.extract(time, W, H, profiler);
    FrameImage image;
    EXPECT_TRUE(renderer.render(frame, image, profiler).ok());
    profiler.endFrame();
    return Shot{imageDigest(image), profiler.lastFrame()->counter("shadows/surfaceMapKept")};
  };
  auto scene = []() { return createEngine(makeCloudTestScene(CloudTestCase::MeshInside).registry); };
  auto place = [](Engine& engine, const vec3& eye, const vec3& boxShift) {
    Registry& r = engine.registry();
    r.view<Camera>().each([&](Entity e, Camera&) { r.get<Transform>(e) = Transform{eye, lookAtRotation(eye, vec3(0.0f)), vec3(1)}; });
    r.view<Mesh>().each([&](Entity e, Mesh&) { r.get<Transform>(e).position += boxShift; });
  };
  const vec3 second(-480.0f, 240.0f, 600.0f);
  std::unique_ptr<Engine> flying = scene();
  Renderer renderer{RenderSettings{}};
  const Shot first = shoot(*flying, renderer, 0);
  place(*flying, second, vec3(0.0f));
  const Shot after = shoot(*flying, renderer, 1);
  std::unique_ptr<Engine> single = scene();
  place(*single, second, vec3(0.0f));
  Renderer fresh{RenderSettings{}};
  const Shot alone = shoot(*single, fresh, 0);
  EXPECT_EQ(first.kept, 0.0);
  EXPECT_EQ(after.kept, 1.0) << "the same surfaces, sun and cloud: the map is kept";
  EXPECT_EQ(alone.kept, 0.0);
  EXPECT_EQ(after.digest, alone.digest);
  EXPECT_NE(after.digest, first.digest) << "the camera moved";
  // The box 40 m further: built again, and its shadow in the cloud moved.
  place(*flying, second, vec3(40.0f, 0.0f, 0.0f));
  const Shot moved = shoot(*flying, renderer, 2);
  std::unique_ptr<Engine> movedAlone = scene();
  place(*movedAlone, second, vec3(40.0f, 0.0f, 0.0f));
  Renderer fresh2{RenderSettings{}};
  EXPECT_EQ(moved.kept, 0.0);
  EXPECT_EQ(moved.digest, shoot(*movedAlone, fresh2, 0).digest);
  EXPECT_NE(moved.digest, after.digest);
}

// A cloud in the shadow of a plate keeps only its ambient share of the
// light: the same picture as the cloud with g = ambient everywhere.
TEST(LightShafts, CloudUnderAPlateKeepsItsAmbientLight) {
  auto frameOf = [](bool plate, std::unique_ptr<Engine>& engine, Profiler& profiler) {
    CloudTestScene s = makeCloudTestScene(CloudTestCase::Outside);
    s.registry.get<Cloud>(s.cloud).terminationTransmittance = 0.0f;  // (the scene has its sun)
    if (plate) {
      const Entity p = s.registry.create();
      s.registry.emplace<Transform>(p, Transform{vec3(0.0f, 1500.0f, 0.0f), quat(1, 0, 0, 0), vec3(20000.0f, 1.0f, 20000.0f)});
      s.registry.emplace<Mesh>(p, Mesh{makePlaneMesh(vec4(0.5f, 0.5f, 0.5f, 1.0f))});
    }
    engine = createEngine(std::move(s.registry));
    profiler.beginFrame(0, 0.0);
    engine->update(FrameTime{}, profiler);
    engine->prepareView(FrameTime{}, W, H, profiler);
    return engine->extract(FrameTime{}, W, H, profiler);
  };
  auto render = [](FrameDescription& frame, LightShafts mode, Profiler& profiler) {
    RenderSettings settings;
    settings.lightShafts = mode;
    settings.mediaShadows = MediaShadows::Off;
    Renderer renderer(settings);
    FrameImage image;
    EXPECT_TRUE(renderer.render(frame, image, profiler).ok());
    return image;
  };
  std::unique_ptr<Engine> e1, e2;
  Profiler p1, p2;
  FrameDescription shaded = frameOf(true, e1, p1);
  const FrameImage exact = render(shaded, LightShafts::Exact, p1);
  const FrameImage coarse = render(shaded, LightShafts::Coarse, p1);
  const FrameImage off = render(shaded, LightShafts::Off, p1);
  // The same frame with the cloud's light set to its ambient share.
  FrameDescription ambient = frameOf(true, e2, p2);
  for (auto& m : ambient.media) {
    const auto* cloud = dynamic_cast<const CloudMedium*>(m.get());
    ASSERT_NE(cloud, nullptr);
    CloudFrameData d = cloud->data();
    auto field = std::make_shared<CloudField>(*d.field);
    std::fill(field->light().begin(), field->light().end(), d.ambient);
    d.field = field;
    auto mesh = std::make_shared<CloudMesh>(*d.mesh);
    for (CloudLeaf& leaf : mesh->leaves) std::fill(std::begin(leaf.g), std::end(leaf.g), d.ambient);
    d.mesh = mesh;
    d.storage = nullptr;
    m = std::make_unique<CloudMedium>(std::move(d));
  }
  const FrameImage expected = render(ambient, LightShafts::Off, p2);
  double worstExact = 0.0, worstCoarse = 0.0, offDiff = 0.0, peak = 0.0;
  for (size_t i = 0; i < expected.color.size(); ++i) {
    peak = std::max(peak, double(glm::length(expected.color[i])));
    worstExact = std::max(worstExact, double(glm::length(exact.color[i] - expected.color[i])));
    worstCoarse = std::max(worstCoarse, double(glm::length(coarse.color[i] - expected.color[i])));
    offDiff = std::max(offDiff, double(glm::length(off.color[i] - expected.color[i])));
  }
  std::printf("cloud under a plate: vs ambient light only, exact %.2e, coarse %.2e, off %.2e (peak %.3f)\n",
              worstExact, worstCoarse, offDiff, peak);
  // Every vertex is behind the plate: ambient + (g - ambient) x 0 is ambient exactly.
  EXPECT_EQ(worstExact, 0.0);
  EXPECT_EQ(worstCoarse, 0.0);
  EXPECT_GT(offDiff, 0.05 * peak);  // the positive control: the sun's share is real
}

}  // namespace
}  // namespace nimbus
