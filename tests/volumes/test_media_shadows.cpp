// Sun shadows cast by media onto surfaces (media_shadows.h): a homogeneous
// box's shadow on a plane against Beer-Lambert along the sun direction
// (analytic chord length), a cloud's against a brute-force march of its
// density, a volume actor's isosurface against the equivalent mesh sphere; the coarse sun-space map against exact shadow rays (tolerances
// from the measured error); maps of unchanged media kept between frames;
// the knob off removes them; a scene without media does no
// shadow-transmittance work.
#include <gtest/gtest.h>

#include <cstdio>
#include <functional>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/primitives.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/media/transfer_function.h"
#include "nimbus/volumes/volume_actor.h"
#include "test_support.h"

namespace nimbus {
namespace {

constexpr int W = 96, H = 64;
const vec3 kSun = glm::normalize(vec3(0.35f, 0.8f, 0.25f));

struct Shot {
  FrameImage image;
  FrameProfile profile;
  std::vector<Aabb> mediaBounds;
  CameraView camera;
};

// A grey plane at `ground`, a sun (intensity `sun`), a uniform sky, a camera
// looking down at the plane from `eye`; `add` puts the shadow caster in.
Shot render(const std::function<void(Registry&)>& add, MediaShadows mode, float ground, const vec3& eye,
            const vec3& target, float sun = 3.0f, int mapResolution = 128) {
  Registry r;
  r.emplace<Sun>(r.create(), Sun{kSun, vec3(1.0f), sun, 0.53f});
  test::addConstantSky(r, vec3(0.1f, 0.12f, 0.15f));
  const Entity plane = r.create();
  r.emplace<Transform>(plane, Transform{vec3(0.0f, ground, 0.0f), quat(1, 0, 0, 0), vec3(20000.0f)});
  r.emplace<Mesh>(plane, Mesh{makePlaneMesh(vec4(0.5f, 0.5f, 0.5f, 1.0f))});
  if (add) add(r);
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{eye, lookAtRotation(eye, target), vec3(1)});
  r.emplace<Camera>(cam, Camera{50.0f, 0.5f, 50000.0f});
  std::unique_ptr<Engine> engine = createEngine(std::move(r));
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  engine->update(FrameTime{}, profiler);
  engine->prepareView(FrameTime{}, W, H, profiler);
  FrameDescription frame = engine->extract(FrameTime{}, W, H, profiler);
  Shot out;
  for (const auto& m : frame.media) out.mediaBounds.push_back(m->bounds());
  out.camera = frame.camera;
  RenderSettings settings;
  settings.mediaShadows = mode;
  settings.shadowMapResolution = mapResolution;
  Renderer renderer(settings);
  EXPECT_TRUE(renderer.render(frame, out.image, profiler).ok());
  profiler.endFrame();
  out.profile = *profiler.lastFrame();
  return out;
}

// The sun's share of each ground pixel that no medium covers on screen:
// (L - ambient) / (unshadowed L - ambient), the transmittance towards the
// sun; -1 where the pixel is not such a ground pixel.
std::vector<float> sunShare(const Shot& shot, const Shot& unshadowed, const Shot& ambient) {
  std::vector<float> out(shot.image.color.size(), -1.0f);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + size_t(x);
      if (!std::isfinite(shot.image.depth[i])) continue;
      const Ray ray = shot.camera.ray(float(x) + 0.5f, float(y) + 0.5f);
      bool seesMedium = false;
      for (const Aabb& b : shot.mediaBounds) {
        float a, c;
        seesMedium = seesMedium || intersectAabb(ray, b, 0.0f, shot.image.depth[i], a, c);
      }
      if (seesMedium) continue;
      const float lit = unshadowed.image.color[i].g - ambient.image.color[i].g;
      if (lit > 1e-4f) out[i] = (shot.image.color[i].g - ambient.image.color[i].g) / lit;
    }
  return out;
}

// ---------------------------------------------------------------- a box

constexpr float kBoxSigma = 0.006f;
const vec3 kBoxCentre(0.0f, 400.0f, 0.0f), kBoxSize(500.0f, 200.0f, 400.0f);

void addBox(Registry& r) {
  const Entity e = r.create();
  r.emplace<Transform>(e, Transform{kBoxCentre, quat(1, 0, 0, 0), kBoxSize});
  r.emplace<HomogeneousMedium>(e, HomogeneousMedium{kBoxSigma, vec3(0.0f)});
}

// Low over the ground, looking at the box's shadow with the box above the view.
const vec3 kEye(-175.0f, 40.0f, 500.0f), kTarget(-175.0f, 0.0f, -200.0f);

TEST(MediaShadows, HomogeneousBoxMatchesBeerLambert) {
  const Shot exact = render(addBox, MediaShadows::Exact, 0.0f, kEye, kTarget);
  const Shot coarse = render(addBox, MediaShadows::Coarse, 0.0f, kEye, kTarget);
  const Shot off = render(addBox, MediaShadows::Off, 0.0f, kEye, kTarget);
  const Shot bare = render(nullptr, MediaShadows::Exact, 0.0f, kEye, kTarget);
  const Shot ambient = render(addBox, MediaShadows::Exact, 0.0f, kEye, kTarget, 0.0f);
  const std::vector<float> e = sunShare(exact, bare, ambient), c = sunShare(coarse, bare, ambient),
                           o = sunShare(off, bare, ambient);
  const Aabb box{kBoxCentre - 0.5f * kBoxSize, kBoxCentre + 0.5f * kBoxSize};
  double worstExact = 0.0, worstCoarse = 0.0, sumCoarse = 0.0;
  int shadowed = 0, checked = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + size_t(x);
      if (e[i] < 0.0f) continue;
      const Ray ray = exact.camera.ray(float(x) + 0.5f, float(y) + 0.5f);
      const vec3 p = ray.origin + exact.image.depth[i] * ray.direction;
      float a = 0.0f, b = 0.0f;
      const float chord = intersectAabb(Ray{p, kSun}, box, 0.0f, kInfinity, a, b) ? b - a : 0.0f;
      const double expected = std::exp(-double(kBoxSigma) * chord);
      shadowed += expected < 0.9;
      worstExact = std::max(worstExact, std::abs(e[i] - expected));
      worstCoarse = std::max(worstCoarse, std::abs(c[i] - expected));
      sumCoarse += (c[i] - expected) * (c[i] - expected);
      EXPECT_NEAR(o[i], 1.0f, 1e-6f) << "the knob off leaves the sun unshadowed";
      ++checked;
    }
  const double rmsCoarse = std::sqrt(sumCoarse / std::max(1, checked));
  std::printf("box shadow: %d ground pixels, %d shadowed; exact max error %.2e; coarse (128^2) max %.3f, rms %.4f\n",
              checked, shadowed, worstExact, worstCoarse, rmsCoarse);
  EXPECT_GT(shadowed, 200);
  // Exact: the shadow ray starts a little off the surface (renderer.cpp,
  // 2e-4 x (1 + distance), about 0.1 m here), which moves the chord near the
  // box's sides by up to 0.2 m: tau by 1e-3.
  EXPECT_LT(worstExact, 2e-3);
  // Coarse (128^2 texels over the box seen from the sun, 16 slices):
  // measured max 0.007 (at the shadow's edge), rms 2e-4.
  EXPECT_LT(worstCoarse, 0.02);
  EXPECT_LT(rmsCoarse, 6e-4);
  EXPECT_GE(exact.profile.counter("rays/mediaShadow"), double(checked));
}

// ---------------------------------------------------------------- a cloud

void addCloud(Registry& r, CloudRenderMode mode) {
  const Entity e = r.create();
  r.emplace<Transform>(e, Transform{});
  Cloud cloud;
  cloud.field = std::make_shared<CloudField>(*cloudTestField());
  cloud.render = mode;
  cloud.extinction = 0.03f;
  r.emplace<Cloud>(e, std::move(cloud));
}

TEST(MediaShadows, CloudShadowMatchesTheLatticeTransmittance) {
  const std::shared_ptr<const CloudField> f = cloudTestField();
  const float bottom = std::min(f->indexToCloud(vec3(0.0f)).y, f->indexToCloud(vec3(f->dims() - 1)).y);
  const float ground = bottom - 250.0f;
  const vec3 eye(-900.0f, ground + 200.0f, 1100.0f), target(200.0f, ground, -200.0f);
  auto cloud = [](CloudRenderMode m) { return [m](Registry& r) { addCloud(r, m); }; };
  // Shadow rays cross the full-resolution lattice (view-independent, so the
  // sun-space map can be kept between frames). The independent reference:
  // Beer-Lambert by brute force, exp(-extinction x sum k(f) ds) with f the
  // trilinear density every 1/8 cell along the ray to the sun (the renderer
  // interpolates k linearly over the 5 tetrahedra of each cell instead).
  const Shot exact = render(cloud(CloudRenderMode::Projected), MediaShadows::Exact, ground, eye, target);
  const Shot coarse = render(cloud(CloudRenderMode::Projected), MediaShadows::Coarse, ground, eye, target);
  const Shot bare = render(nullptr, MediaShadows::Exact, ground, eye, target);
  const Shot ambient = render(cloud(CloudRenderMode::Projected), MediaShadows::Exact, ground, eye, target, 0.0f);
  EXPECT_TRUE(writePng(test::outputDir("media-shadows-cloud") / "exact.png", exact.image).ok());
  EXPECT_TRUE(writePng(test::outputDir("media-shadows-cloud") / "coarse.png", coarse.image).ok());
  const std::vector<float> e = sunShare(exact, bare, ambient), c = sunShare(coarse, bare, ambient);
  const Cloud defaults;
  const float fmax = f->maxDensity(), f0 = defaults.densityThreshold * fmax;
  auto density = [&](vec3 q) {  // trilinear in index space, 0 outside
    const glm::ivec3 d = f->dims();
    if (q.x < 0 || q.y < 0 || q.z < 0 || q.x > float(d.x - 1) || q.y > float(d.y - 1) || q.z > float(d.z - 1)) return 0.0f;
    const glm::ivec3 i = glm::min(glm::ivec3(q), d - 2);
    const vec3 t = q - vec3(i);
    float v = 0.0f;
    for (int k = 0; k < 8; ++k) {
      const glm::ivec3 o(k & 1, (k >> 1) & 1, (k >> 2) & 1);
      const float w = (o.x ? t.x : 1 - t.x) * (o.y ? t.y : 1 - t.y) * (o.z ? t.z : 1 - t.z);
      v += w * f->density()[f->index(i.x + o.x, i.y + o.y, i.z + o.z)];
    }
    return v;
  };
  struct Err {
    double sum = 0.0, max = 0.0;
    void add(double d) {
      sum += d * d;
      max = std::max(max, std::abs(d));
    }
  } bruteErr, mapErr;
  int n = 0, shadowed = 0;
  const float ds = 0.125f * f->cellSize();
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + size_t(x);
      if (e[i] < 0.0f) continue;
      const Ray ray = exact.camera.ray(float(x) + 0.5f, float(y) + 0.5f);
      const vec3 p = ray.origin + exact.image.depth[i] * ray.direction;
      double tau = 0.0;
      for (float t = 0.5f * ds; t < 4000.0f; t += ds) {
        const float fv = density(f->cloudToIndex(p + t * kSun));
        tau += double(0.03f * std::max(fv - f0, 0.0f) / (fmax - f0)) * ds;
      }
      const double brute = std::exp(-tau);
      ++n;
      shadowed += brute < 0.8;
      bruteErr.add(e[i] - brute);
      mapErr.add(c[i] - e[i]);
    }
  auto rms = [&](const Err& x) { return std::sqrt(x.sum / std::max(1, n)); };
  std::printf("cloud shadow: %d ground pixels, %d shadowed; exact vs brute-force Beer-Lambert rms %.4f max %.4f; coarse "
              "map vs exact rms %.4f max %.4f\n", n, shadowed, rms(bruteErr), bruteErr.max, rms(mapErr), mapErr.max);
  EXPECT_GT(shadowed, 100);
  // Measured: exact against brute force rms 0.0019, max 0.036 (linear over
  // tetrahedra against trilinear); the 128^2 map against exact rays rms
  // 0.0010, max 0.030 (at shadow edges).
  EXPECT_LT(rms(bruteErr), 0.004);
  EXPECT_LT(bruteErr.max, 0.07);
  EXPECT_LT(rms(mapErr), 0.002);
  EXPECT_LT(mapErr.max, 0.05);
}

// ---------------------------------------------------------------- an isosurface

TEST(MediaShadows, IsosurfaceCastsTheShadowOfTheEquivalentSphere) {
  // The sphere phantom's isosurface f = 0.25 is the sphere |p| = 0.45 of the
  // [-1, 1] cube: 45 m across a grid scaled to 200 m.
  const vec3 centre(0.0f, 150.0f, 0.0f);
  auto actor = [&](Registry& r) {
    VolumeActor a;
    a.grid = makeSpherePhantom(64, 0.6f, 0.2f);
    a.transferFunction = std::make_shared<TransferFunction>(
        transferFunctionPreset("ct-soft-tissue")->rescaled(0.0, 1.0, a.grid->minValue(), a.grid->maxValue()));
    a.mode = VolumeRenderMode::Isosurface;
    a.isosurfaces = {Isosurface{0.25f, vec3(0.8f), 1.0f}};
    const Entity e = r.create();
    r.emplace<Transform>(e, Transform{centre, quat(1, 0, 0, 0), vec3(1000.0f)});
    r.emplace<VolumeActor>(e, a);
  };
  auto sphere = [&](Registry& r) {
    const Entity e = r.create();
    r.emplace<Transform>(e, Transform{centre, quat(1, 0, 0, 0), vec3(90.0f)});
    r.emplace<Mesh>(e, Mesh{makeSphereMesh(vec4(0.8f, 0.8f, 0.8f, 1.0f), 128)});
  };
  // Looking down at the shadow, which lies 150 m / sun height along the sun's horizontal direction.
  const vec3 shadow = centre - (centre.y / kSun.y) * kSun;
  const vec3 eye = shadow + vec3(0.0f, 160.0f, 220.0f), target = shadow;
  const Shot iso = render(actor, MediaShadows::Exact, 0.0f, eye, target);
  const Shot mesh = render(sphere, MediaShadows::Exact, 0.0f, eye, target);
  const Shot off = render(actor, MediaShadows::Off, 0.0f, eye, target);
  EXPECT_TRUE(writePng(test::outputDir("media-shadows-iso") / "iso.png", iso.image).ok());
  EXPECT_TRUE(writePng(test::outputDir("media-shadows-iso") / "mesh.png", mesh.image).ok());
  // Shadowed ground pixels: darker than the unshadowed ground by half the sun.
  const Shot bare = render(nullptr, MediaShadows::Exact, 0.0f, eye, target);
  const Shot ambient = render(nullptr, MediaShadows::Exact, 0.0f, eye, target, 0.0f);
  int both = 0, onlyIso = 0, onlyMesh = 0, offShadowed = 0;
  const Aabb sphereBox{centre - vec3(46.0f), centre + vec3(46.0f)};
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + size_t(x);
      const Ray ray = iso.camera.ray(float(x) + 0.5f, float(y) + 0.5f);
      float a, b;
      if (!std::isfinite(bare.image.depth[i]) || intersectAabb(ray, sphereBox, 0.0f, kInfinity, a, b)) continue;
      const float lit = bare.image.color[i].g - ambient.image.color[i].g;
      const bool si = iso.image.color[i].g - ambient.image.color[i].g < 0.5f * lit;
      const bool sm = mesh.image.color[i].g - ambient.image.color[i].g < 0.5f * lit;
      offShadowed += off.image.color[i].g - ambient.image.color[i].g < 0.5f * lit;
      both += si && sm;
      onlyIso += si && !sm;
      onlyMesh += sm && !si;
    }
  std::printf("isosurface shadow: %d pixels in both, %d only iso, %d only mesh\n", both, onlyIso, onlyMesh);
  EXPECT_GT(both, 150);
  // Measured: 278 pixels in both, 1 in one only (the mesh is a 128-segment
  // polygon, the isosurface trilinear in 64^3 samples).
  EXPECT_LT(onlyIso + onlyMesh, 0.03 * both);
  EXPECT_EQ(offShadowed, 0);
}

// ---------------------------------------------------------------- maps kept between frames

TEST(MediaShadows, MapsOfUnchangedMediaAreKeptAndGiveTheSamePicture) {
  Registry r;
  const Entity sun = r.create();
  r.emplace<Sun>(sun, Sun{kSun, vec3(1.0f), 3.0f, 0.53f});
  const Entity plane = r.create();
  r.emplace<Transform>(plane, Transform{vec3(0.0f), quat(1, 0, 0, 0), vec3(20000.0f)});
  r.emplace<Mesh>(plane, Mesh{makePlaneMesh(vec4(0.5f, 0.5f, 0.5f, 1.0f))});
  addBox(r);
  addCloud(r, CloudRenderMode::Projected);
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{kEye, lookAtRotation(kEye, kTarget), vec3(1)});
  r.emplace<Camera>(cam, Camera{50.0f, 0.5f, 50000.0f});
  std::unique_ptr<Engine> engine = createEngine(std::move(r));
  Renderer renderer;  // coarse maps by default
  auto frame = [&](uint64_t i, Renderer& with) {
    Profiler profiler;
    profiler.beginFrame(i, 0.0);
    engine->update(FrameTime{i, 0.0, 0.0}, profiler);
    engine->prepareView(FrameTime{i, 0.0, 0.0}, W, H, profiler);
    FrameDescription f = engine->extract(FrameTime{i, 0.0, 0.0}, W, H, profiler);
    FrameImage image;
    EXPECT_TRUE(with.render(f, image, profiler).ok());
    profiler.endFrame();
    return std::make_pair(*profiler.lastFrame(), image);
  };
  const auto first = frame(0, renderer);
  EXPECT_EQ(first.first.counter("shadows/mapsBuilt"), 2.0);
  const auto second = frame(1, renderer);
  EXPECT_EQ(second.first.counter("shadows/mapsBuilt"), 0.0);
  EXPECT_EQ(second.first.counter("shadows/mapsKept"), 2.0);
  EXPECT_EQ(second.second.color, first.second.color) << "a kept map is the map it would build";
  // Positive control: the sun moves, the maps are built again.
  engine->registry().get<Sun>(sun).direction = glm::normalize(vec3(0.3f, 0.8f, 0.3f));
  const auto moved = frame(2, renderer);
  EXPECT_EQ(moved.first.counter("shadows/mapsBuilt"), 2.0);
  EXPECT_NE(moved.second.color, first.second.color);
}

// ---------------------------------------------------------------- absent effects

TEST(MediaShadows, NoMediaNoShadowWork) {
  auto box = [](Registry& r) {
    const Entity e = r.create();
    r.emplace<Transform>(e, Transform{vec3(0.0f, 50.0f, 0.0f), quat(1, 0, 0, 0), vec3(40.0f)});
    r.emplace<Mesh>(e, Mesh{makeBoxMesh(vec4(0.7f))});
  };
  for (MediaShadows mode : {MediaShadows::Coarse, MediaShadows::Exact}) {
    const Shot s = render(box, mode, 0.0f, kEye, kTarget);
    EXPECT_EQ(s.profile.counter("rays/mediaShadow", -1.0), 0.0);
    EXPECT_EQ(s.profile.find("render/media/shadowMaps"), nullptr);
    EXPECT_EQ(s.profile.find("render/surfaces/mediaShadows"), nullptr);
    // Positive control: one medium makes the work happen.
    const Shot m = render(addBox, mode, 0.0f, kEye, kTarget);
    EXPECT_GT(m.profile.counter("rays/mediaShadow"), 100.0);
    EXPECT_NE(m.profile.find("render/surfaces/mediaShadows"), nullptr);
    EXPECT_EQ(m.profile.find("render/media/shadowMaps") != nullptr, mode == MediaShadows::Coarse);
  }
}

}  // namespace
}  // namespace nimbus
