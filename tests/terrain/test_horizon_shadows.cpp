// Terrain shadows from a horizon map (terrain/horizon_map.h, the
// `terrain.shadows` knob): the map's tangents against a brute-force search
// along each of its lines; its sun visibility against a fine march over the
// field; in the renderer, against shadow rays on the rendered mesh, with
// the positive control that no shadow ray meets the terrain, while a mesh
// over the terrain still casts its shadow by a ray and a second terrain
// turns the maps off; bit-identical on 1 and 4 threads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "nimbus/content/terrain_sources.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/engine/primitives.h"
#include "nimbus/engine/renderer.h"
#include "nimbus/terrain/horizon_map.h"
#include "nimbus/terrain/module.h"
#include "test_support.h"

namespace nimbus {
namespace {

std::shared_ptr<HeightField> hills(int size, float spacing, float height, uint32_t seed) {
  ProceduralTerrainParams p;
  p.size = size;
  p.spacing = spacing;
  p.height = height;
  p.seed = seed;
  return *makeProceduralTerrain(p);
}

vec3 sunFrom(float azimuthDegrees, float elevationDegrees) {
  const float az = glm::radians(azimuthDegrees), el = glm::radians(elevationDegrees);
  return vec3(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
}

bool onField(const HeightField& f, vec2 p) {
  return p.x >= 0.0f && p.y >= 0.0f && p.x <= f.extent().x && p.y <= f.extent().y;
}

// Every grid point's tangent is the steepest rise to any point ahead of it
// on its line, found here by trying them all.
TEST(HorizonMap, TangentsAreTheSteepestRiseAlongEachLine) {
  const auto field = hills(65, 10.0f, 300.0f, 3);
  double worst = 0.0;
  int checked = 0, withHorizon = 0;
  for (const vec3 sun : {sunFrom(0.0f, 20.0f), sunFrom(90.0f, 35.0f), sunFrom(45.0f, 10.0f), sunFrom(203.7f, 25.0f)}) {
    const HorizonMap m = HorizonMap::build(*field, sun);
    const glm::ivec2 n = m.gridSize();
    for (int iv = 0; iv < n.y; iv += 3) {
      for (int iu = 0; iu < n.x; ++iu) {
        const vec2 p = m.position(iu, iv);
        if (!onField(*field, p)) continue;
        const float hp = field->sample(p.x / field->spacing().x, p.y / field->spacing().y);
        float best = HorizonMap::kNoHorizon;
        for (int ju = iu + 1; ju < n.x; ++ju) {
          const vec2 q = m.position(ju, iv);
          if (!onField(*field, q)) continue;
          const float hq = field->sample(q.x / field->spacing().x, q.y / field->spacing().y);
          best = std::max(best, (hq - hp) / (float(ju - iu) * m.step()));
        }
        ++checked;
        if (best == HorizonMap::kNoHorizon) {
          EXPECT_EQ(m.at(iu, iv), HorizonMap::kNoHorizon);
          continue;
        }
        ++withHorizon;
        const double e = double(std::abs(m.at(iu, iv) - best)) / (1.0 + std::abs(best));
        worst = std::max(worst, e);
      }
    }
  }
  RecordProperty("worst_relative_difference", std::to_string(worst));
  EXPECT_GT(withHorizon, checked / 2);
  // The hull's tangent is the search's maximum, the same float expression
  // (measured: equal at every point).
  EXPECT_LT(worst, 1e-6);
}

// Sun visibility from the map against a march towards the sun over the
// bilinear field, a tenth of a spacing a step, at random points.
TEST(HorizonMap, SunVisibilityMatchesAMarchOverTheField) {
  const float kStep = 1.0f;  // metres, a tenth of a spacing
  const auto field = hills(129, 10.0f, 400.0f, 11);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ux(0.0f, field->extent().x), uz(0.0f, field->extent().y);
  for (const vec3 sun : {sunFrom(30.0f, 15.0f), sunFrom(250.0f, 30.0f)}) {
    const HorizonMap m = HorizonMap::build(*field, sun);
    int disagree = 0, shadowed = 0;
    const int n = 4000;
    const vec2 along = vec2(sun.x, sun.z) / std::sqrt(sun.x * sun.x + sun.z * sun.z);
    const float rise = sun.y / std::sqrt(sun.x * sun.x + sun.z * sun.z);
    for (int k = 0; k < n; ++k) {
      const vec2 p(ux(rng), uz(rng));
      const float h0 = field->sample(p.x / 10.0f, p.y / 10.0f);
      bool lit = true;
      for (float d = kStep; lit; d += kStep) {
        const vec2 q = p + d * along;
        if (!onField(*field, q)) break;
        if (field->sample(q.x / 10.0f, q.y / 10.0f) > h0 + d * rise) lit = false;
      }
      shadowed += lit ? 0 : 1;
      disagree += lit != m.sunVisible(p.x, p.y) ? 1 : 0;
    }
    RecordProperty("disagreeing_fraction", std::to_string(double(disagree) / n));
    EXPECT_GT(shadowed, n / 20) << "the sun must be low enough to shadow";
    EXPECT_LT(shadowed, n * 19 / 20);
    // Measured 5.1 % and 6.7 % on this rough field (400 m of relief over
    // 1.3 km, shadow edges everywhere): points near an edge, where the map
    // interpolates the tangents of its points 10 m apart (a march 10 m a
    // step still disagrees on 4.4-4.6 %).
    EXPECT_LT(double(disagree) / n, 0.08);
  }
}

TEST(HorizonMap, OverheadSunShadowsNothing) {
  const auto field = hills(33, 10.0f, 300.0f, 1);
  const HorizonMap m = HorizonMap::build(*field, vec3(0.0f, 1.0f, 0.0f));
  for (float x = 0.0f; x <= 320.0f; x += 17.0f)
    for (float z = 0.0f; z <= 320.0f; z += 13.0f) EXPECT_TRUE(m.sunVisible(x, z));
}

// The renderer with the terrain's horizon map against shadow rays.
constexpr int W = 160, H = 96;

struct ShadowScene {
  TerrainShadows shadows = TerrainShadows::Rays;
  bool box = false;  // a box standing over the terrain, casting a shadow on it
  int threads = 0;
  bool castShadows = true;  // false: the sun lights every point facing it
  bool secondTerrain = false;  // another terrain beside the first, with its own horizon
};

struct Result {
  FrameImage image;
  double shadowRays = 0.0, horizonTests = 0.0;
};

// Three round hills on flat ground, 1280 m across, seen from above.
std::shared_ptr<HeightField> hillsOnAPlain() {
  const int n = 129;
  const float spacing = 10.0f;
  std::vector<float> h(size_t(n) * size_t(n));
  const vec3 hill[3] = {{400.0f, 500.0f, 160.0f}, {800.0f, 700.0f, 120.0f}, {550.0f, 900.0f, 200.0f}};
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      float v = 0.0f;
      for (const vec3& c : hill) {
        const float dx = float(i) * spacing - c.x, dz = float(j) * spacing - c.y;
        v += c.z * std::exp(-(dx * dx + dz * dz) / (2.0f * 90.0f * 90.0f));
      }
      h[size_t(j) * size_t(n) + size_t(i)] = v;
    }
  return std::make_shared<HeightField>(n, spacing, std::move(h));
}

Result renderShadows(const ShadowScene& s) {
  Registry r;
  const Entity cam = r.create();
  const vec3 eye(0.0f, 850.0f, 420.0f), target(0.0f, 0.0f, -30.0f);
  r.emplace<Transform>(cam, Transform{eye, lookAtRotation(eye, target), vec3(1)});
  r.emplace<Camera>(cam, Camera{50.0f, 0.5f, 50000.0f});
  r.emplace<Sun>(r.create(), Sun{sunFrom(60.0f, 18.0f), vec3(1.0f), 3.0f, 0.53f});
  test::addConstantSky(r, vec3(0.1f, 0.12f, 0.15f));
  const Entity land = r.create();
  r.emplace<Transform>(land, Transform{vec3(0.0f), quat(1, 0, 0, 0), vec3(1)});
  Terrain t;
  t.field = hillsOnAPlain();
  t.pixelError = 1.0f;
  t.tileSize = 32;
  t.shadows = s.shadows;
  r.emplace<Terrain>(land, t);
  if (s.secondTerrain) {
    const Entity other = r.create();
    r.emplace<Transform>(other, Transform{vec3(1280.0f, 0.0f, 0.0f), quat(1, 0, 0, 0), vec3(1)});
    r.emplace<Terrain>(other, t);
  }
  if (s.box) {
    const Entity b = r.create();
    r.emplace<Transform>(b, Transform{vec3(-250.0f, 90.0f, 150.0f), quat(1, 0, 0, 0), vec3(120.0f, 20.0f, 120.0f)});
    r.emplace<Mesh>(b, Mesh{makeBoxMesh(vec4(0.8f, 0.8f, 0.8f, 1.0f))});
  }
  Engine engine(std::move(r));
  registerTerrainSystems(engine);
  RenderSettings settings;
  settings.threads = s.threads;
  settings.shadows = s.castShadows;
  Profiler profiler;
  Result out;
  out.image = test::renderFrame(engine, W, H, 0.0, settings, &profiler);
  out.shadowRays = test::counter(profiler, "rays/shadow");
  out.horizonTests = test::counter(profiler, "rays/shadowHorizon");
  return out;
}

// Pixels whose brightness differs by more than a quarter of the brighter:
// their sun visibility differs (the sun gives most of the light here).
double differingFraction(const FrameImage& a, const FrameImage& b) {
  int n = 0;
  for (size_t i = 0; i < a.color.size(); ++i) {
    const float la = a.color[i].x + a.color[i].y + a.color[i].z, lb = b.color[i].x + b.color[i].y + b.color[i].z;
    if (std::abs(la - lb) > 0.25f * std::max(la, lb)) ++n;
  }
  return double(n) / double(a.color.size());
}

TEST(HorizonShadows, MatchShadowRaysAndTraceNoneAgainstTheTerrain) {
  const Result rays = renderShadows({TerrainShadows::Rays});
  const Result horizon = renderShadows({TerrainShadows::Horizon});
  // Positive control: the same sun tests, answered by the map, no ray traced.
  EXPECT_GT(rays.shadowRays, 0.25 * W * H);
  EXPECT_EQ(rays.horizonTests, 0.0);
  EXPECT_EQ(horizon.shadowRays, 0.0) << "no other surface: no shadow ray is needed";
  EXPECT_EQ(horizon.horizonTests, rays.shadowRays);
  // The scene has shadows to get right: without them this many pixels change.
  const Result unshadowed = renderShadows({TerrainShadows::Rays, false, 0, false});
  const double shadowed = differingFraction(rays.image, unshadowed.image);
  RecordProperty("shadowed_fraction", std::to_string(shadowed));
  EXPECT_GT(shadowed, 0.04);  // measured 5.1 %: the hills' long shadows at 18 degrees
  const double diff = differingFraction(rays.image, horizon.image);
  RecordProperty("differing_fraction", std::to_string(diff));
  // Measured 0.40 %: along the shadows' edges, where the full-resolution
  // field and the 1 px mesh disagree by up to a sample.
  EXPECT_LT(diff, 0.006);
  EXPECT_GT(diff, 0.0) << "the map sees the full-resolution field, the rays the C-LOD mesh";
}

TEST(HorizonShadows, OtherSurfacesStillCastTheirShadowsByRays) {
  const Result rays = renderShadows({TerrainShadows::Rays, true});
  const Result horizon = renderShadows({TerrainShadows::Horizon, true});
  const Result horizonNoBox = renderShadows({TerrainShadows::Horizon, false});
  EXPECT_GT(horizon.shadowRays, 0.0) << "the box is traced against";
  EXPECT_LT(horizon.shadowRays, rays.shadowRays) << "the points the map shadows trace no ray";
  // The box's shadow: what the box scene darkens against the one without.
  const double boxShadow = differingFraction(horizon.image, horizonNoBox.image);
  RecordProperty("box_shadow_fraction", std::to_string(boxShadow));
  EXPECT_GT(boxShadow, 0.03);  // measured 4.3 %
  EXPECT_LT(differingFraction(rays.image, horizon.image), 0.006);
}

// Two terrains, each with its own horizon map: each must shadow the other,
// which neither map knows, so both trace rays.
TEST(HorizonShadows, TwoTerrainsTraceRays) {
  ShadowScene s{TerrainShadows::Horizon};
  s.secondTerrain = true;
  const Result two = renderShadows(s);
  s.shadows = TerrainShadows::Rays;
  const Result rays = renderShadows(s);
  EXPECT_EQ(two.horizonTests, 0.0);
  EXPECT_GT(rays.shadowRays, 0.0);
  EXPECT_EQ(two.shadowRays, rays.shadowRays);
  EXPECT_EQ(imageDigest(two.image), imageDigest(rays.image)) << "as with rays alone";
}

// A map the memory limit refuses: the terrain's shadows are rays, the
// picture that of the rays mode.
TEST(HorizonShadows, AMapOverTheMemoryLimitFallsBackToRays) {
  const uint64_t limit = memoryLimit();
  // The hills' 129^2 field needs a 176 x 176 map at this sun: 124 kB.
  setMemoryLimit(64 * 1024);
  const Result refused = renderShadows({TerrainShadows::Horizon});
  setMemoryLimit(limit);
  const Result rays = renderShadows({TerrainShadows::Rays});
  EXPECT_EQ(refused.horizonTests, 0.0);
  EXPECT_EQ(refused.shadowRays, rays.shadowRays);
  EXPECT_EQ(imageDigest(refused.image), imageDigest(rays.image));
  // Positive control: under the limit the same scene uses its map.
  EXPECT_GT(renderShadows({TerrainShadows::Horizon}).horizonTests, 0.0);
}

TEST(HorizonShadows, BitIdenticalOnOneAndFourThreads) {
  const Result one = renderShadows({TerrainShadows::Horizon, true, 1});
  const Result four = renderShadows({TerrainShadows::Horizon, true, 4});
  EXPECT_EQ(imageDigest(one.image), imageDigest(four.image));
  EXPECT_GT(one.horizonTests, 0.0);
}

}  // namespace
}  // namespace nimbus
