// Camera paths against the ground (content/path_check.h): every built-in
// path stays above its terrain and outside its meshes at every frame of a
// 30 fps rendering; a path through a hill is reported with its times, and
// one above it is not; clampAboveTerrain lifts a path only where it must;
// a camera under a height field renders as rock and is flagged, one inside
// ground fog is an ordinary frame.
#include <gtest/gtest.h>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/path_check.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/primitives.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/terrain/terrain.h"
#include "test_support.h"

namespace nimbus {
namespace {

// The rendered C-LOD surface is within a few centimetres of the full-resolution
// one near the camera (pixel-error bound); a metre of margin covers it many times.
constexpr float kTestClearance = 1.0f;

std::string listed(const std::vector<PathObstruction>& found) {
  std::string s;
  for (const PathObstruction& o : found) s += "\n  " + describe(o);
  return s;
}

TEST(BuiltinPaths, EveryScenePathStaysAboveTheGroundAtEveryFrame) {
  int checked = 0;
  for (const BuiltinSceneInfo& info : builtinScenes()) {
    Result<Registry> scene = makeBuiltinScene(info.name);
    ASSERT_TRUE(scene.ok()) << info.name;
    std::unique_ptr<Engine> engine = createEngine(std::move(scene).value());
    Entity camera;
    const CameraPathCurve* path = activeCameraPath(engine->registry(), &camera);
    if (!path) continue;
    const std::vector<double> times = pathFrameTimes(*path, 30.0);
    EXPECT_GE(times.size(), size_t(30.0 * path->duration()));
    const std::vector<PathObstruction> found =
        findPathObstructions(engine->registry(), *path, times, kTestClearance, camera);
    EXPECT_TRUE(found.empty()) << "builtin:" << info.name << listed(found);
    ++checked;
  }
  EXPECT_GE(checked, 5);  // default, volume-head, clouds, terrain, clouds-paper at least
}

TEST(BuiltinPaths, EveryNamedPathStaysAboveTheGroundAtEveryFrame) {
  for (const BuiltinPathInfo& info : builtinPaths()) {
    Result<Registry> scene = makeBuiltinScene(info.scene);
    ASSERT_TRUE(scene.ok()) << info.scene;
    std::unique_ptr<Engine> engine = createEngine(std::move(scene).value());
    Entity camera;
    const CameraPathCurve* own = activeCameraPath(engine->registry(), &camera);
    ASSERT_NE(own, nullptr) << info.scene;
    Result<CameraPathCurve> path = makeBuiltinPath(info.name, *own);
    ASSERT_TRUE(path.ok()) << info.name;
    const std::vector<PathObstruction> found =
        findPathObstructions(engine->registry(), *path, pathFrameTimes(*path, 30.0), kTestClearance, camera);
    EXPECT_TRUE(found.empty()) << "builtin path " << info.name << listed(found);
  }
}

TEST(BuiltinPaths, TheFogDescentFliesInsideTheFog) {
  // The terrain flight's frames from 15 to 18 s are inside the valley fog
  // (above the ground, below the fog's top): the use case stays allowed.
  TerrainTestScene s = makeTerrainFlythroughScene(2049, 20.0);
  const Registry& r = s.registry;
  const Terrain& t = r.get<Terrain>(s.terrain);
  const GroundFog& fog = r.get<GroundFog>(s.terrain);
  const CameraPathCurve& path = *r.get<CameraPath>(s.camera).curve;
  int inside = 0, samples = 0;
  for (double time = 15.0; time <= 18.0 + 1e-9; time += 1.0 / 30.0, ++samples) {
    const vec3 p = path.position(time);
    const std::optional<float> ground = terrainSurfaceHeight(*t.field, vec3(0.0f), p.x, p.z);
    ASSERT_TRUE(ground.has_value()) << time;
    EXPECT_GT(p.y, *ground + kTestClearance) << "t = " << time;
    if (p.y < fog.valleyLevel) ++inside;
  }
  EXPECT_EQ(inside, samples) << "frames between 15 and 18 s outside the fog layer";
}

// A 2 km flat terrain at height 0 with a 100 m cone in its middle.
Registry hillScene() {
  Registry r;
  const int n = 129;
  const float spacing = 16.0f, half = 0.5f * spacing * float(n - 1);
  std::vector<float> h(size_t(n) * size_t(n));
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const float x = float(i) * spacing - half, z = float(j) * spacing - half;
      h[size_t(j) * size_t(n) + size_t(i)] = std::max(0.0f, 100.0f - 0.25f * std::sqrt(x * x + z * z));
    }
  const Entity e = r.create();
  r.emplace<Name>(e, Name{"hill"});
  r.emplace<Transform>(e, Transform{});
  Terrain t;
  t.field = std::make_shared<HeightField>(n, spacing, std::move(h));
  r.emplace<Terrain>(e, std::move(t));
  return r;
}

CameraPathCurve straightPath(float height) {
  // 10 s along x through the cone's axis at a constant height.
  std::vector<CameraKeyframe> keys = {{0.0, vec3(-500.0f, height, 0.0f), std::nullopt, vec3(0.0f, height, 0.0f)},
                                      {10.0, vec3(500.0f, height, 0.0f), std::nullopt, vec3(1000.0f, height, 0.0f)}};
  return *CameraPathCurve::create(std::move(keys), "test");
}

TEST(PathObstructions, APathThroughAHillIsReportedWithItsTimes) {
  const Registry r = hillScene();
  // At 50 m the camera is inside the cone where |x| < 200 m: t in (3, 7) s.
  const CameraPathCurve path = straightPath(50.0f);
  const std::vector<PathObstruction> found = findPathObstructions(r, path, pathFrameTimes(path, 30.0));
  ASSERT_EQ(found.size(), 1u) << listed(found);
  EXPECT_EQ(found[0].what, "terrain 'hill'");
  EXPECT_NEAR(found[0].from, 3.0, 1.0 / 30.0 + 1e-9);
  EXPECT_NEAR(found[0].to, 7.0, 1.0 / 30.0 + 1e-9);
  EXPECT_NEAR(found[0].deepest, 50.0f, 0.5f);  // at the apex
  EXPECT_NE(describe(found[0]).find("3.0"), std::string::npos) << describe(found[0]);
  // 110 m clears the apex; with 20 m of clearance asked it does not.
  const CameraPathCurve high = straightPath(110.0f);
  EXPECT_TRUE(findPathObstructions(r, high, pathFrameTimes(high, 30.0)).empty());
  EXPECT_EQ(findPathObstructions(r, high, pathFrameTimes(high, 30.0), 20.0f).size(), 1u);
}

TEST(PathObstructions, MeshesAreSolidAndSheetsHaveAnUnderside) {
  Registry r;
  const Entity box = r.create();
  r.emplace<Name>(box, Name{"crate"});
  r.emplace<Transform>(box, Transform{vec3(0.0f, 5.0f, 0.0f), quat(1, 0, 0, 0), vec3(4.0f)});
  r.emplace<Mesh>(box, Mesh{makeBoxMesh(vec4(1.0f))});
  const Entity sheet = r.create();
  r.emplace<Name>(sheet, Name{"floor"});
  r.emplace<Transform>(sheet, Transform{vec3(0.0f, -1.0f, 0.0f), quat(1, 0, 0, 0), vec3(100.0f)});
  r.emplace<Mesh>(sheet, Mesh{makePlaneMesh(vec4(1.0f))});
  const Mesh& m = r.get<Mesh>(box);
  const mat4 world = r.get<Transform>(box).matrix();
  EXPECT_TRUE(meshContainsPoint(*m.asset, world, vec3(0.0f, 5.0f, 0.0f)));
  EXPECT_TRUE(meshContainsPoint(*m.asset, world, vec3(1.9f, 3.1f, -1.9f)));
  EXPECT_FALSE(meshContainsPoint(*m.asset, world, vec3(0.0f, 7.1f, 0.0f)));
  EXPECT_FALSE(meshContainsPoint(*m.asset, world, vec3(0.0f, 2.9f, 0.0f)));
  EXPECT_FALSE(meshContainsPoint(*m.asset, world, vec3(2.1f, 5.0f, 0.0f)));
  // Through the box's centre, where the vertical ray meets its diagonal edges.
  EXPECT_TRUE(meshContainsPoint(*m.asset, world, vec3(0.0f, 4.0f, 0.0f)));

  std::vector<CameraKeyframe> keys = {{0.0, vec3(-10.0f, 5.0f, 0.0f), std::nullopt, vec3(0.0f, 5.0f, 0.0f)},
                                      {2.0, vec3(10.0f, 5.0f, 0.0f), std::nullopt, vec3(20.0f, 5.0f, 0.0f)},
                                      {4.0, vec3(10.0f, -5.0f, 0.0f), std::nullopt, vec3(20.0f, -5.0f, 0.0f)}};
  const CameraPathCurve path = *CameraPathCurve::create(std::move(keys), "test");
  const std::vector<PathObstruction> found = findPathObstructions(r, path, pathFrameTimes(path, 30.0));
  ASSERT_EQ(found.size(), 2u) << listed(found);
  EXPECT_EQ(found[0].what, "mesh 'crate'");
  // The reference: the frames whose camera is inside the box's faces.
  double first = -1.0, last = -1.0;
  for (double t : pathFrameTimes(path, 30.0)) {
    const vec3 p = path.position(t);
    if (std::abs(p.x) < 2.0f && std::abs(p.y - 5.0f) < 2.0f && std::abs(p.z) < 2.0f) {
      if (first < 0.0) first = t;
      last = t;
    }
  }
  ASSERT_GE(first, 0.0);
  EXPECT_EQ(found[0].from, first);
  EXPECT_EQ(found[0].to, last);
  EXPECT_EQ(found[1].what, "mesh 'floor'");
  EXPECT_GT(found[1].from, 2.0);
  EXPECT_NEAR(found[1].to, 4.0, 1e-9);
}

TEST(ClampAboveTerrain, LiftsThePathOnlyWhereItMust) {
  const Registry r = hillScene();
  const CameraPathCurve path = straightPath(50.0f);
  const CameraPathCurve clamped = clampPathAboveTerrain(r, path, 5.0f);
  EXPECT_TRUE(findPathObstructions(r, clamped, pathFrameTimes(clamped, 120.0), 5.0f - 0.01f).empty())
      << listed(findPathObstructions(r, clamped, pathFrameTimes(clamped, 120.0), 5.0f - 0.01f));
  // The lift is needed from 2.8 to 7.2 s (where the cone is above 45 m) and
  // ramps in and out over twice the smoothing (1 s); beyond, the path is the original.
  for (double t : {0.0, 1.0, 1.7, 8.3, 9.0, 10.0}) EXPECT_NEAR(clamped.position(t).y, 50.0f, 1e-3f) << t;
  EXPECT_GT(clamped.position(2.2).y, 50.1f);
  EXPECT_NEAR(clamped.position(5.0).y, 105.0f, 0.5f);  // the apex plus the clearance
  // Positive control: a path that clears is returned as it was (its two keys).
  const CameraPathCurve high = straightPath(120.0f);
  EXPECT_EQ(clampPathAboveTerrain(r, high, 5.0f).keys().size(), 2u);
  EXPECT_GT(clamped.keys().size(), 2u);
}

TEST(ClampAboveTerrain, TheSceneFileMemberIsAppliedWhenTheEngineIsCreated) {
  const std::string scene = R"({
    "entities": [
      {"name": "hill", "terrain": {"source": {"procedural": {"size": 65, "spacing": 30, "height": 600, "seed": 3}}}},
      {"name": "camera", "camera": {}, "transform": {},
       "cameraPath": {"clampAboveTerrain": 25, "keyframes": [
         {"time": 0, "position": [-900, 0, 0], "lookAt": [0, 0, 0]},
         {"time": 4, "position": [900, 0, 0], "lookAt": [1800, 0, 0]}]}}
    ]})";
  Result<Registry> loaded = parseScene(scene, "clamp.json", ".", fullSceneSchema());
  ASSERT_TRUE(loaded.ok()) << loaded.error().format();
  {
    Entity camera;
    const CameraPathCurve* raw = activeCameraPath(*loaded, &camera);
    ASSERT_NE(raw, nullptr);
    ASSERT_EQ(raw->clampAboveTerrain(), std::optional<float>(25.0f));
    EXPECT_FALSE(findPathObstructions(*loaded, *raw, pathFrameTimes(*raw, 30.0)).empty());  // it needs the clamp
  }
  std::unique_ptr<Engine> engine = createEngine(std::move(loaded).value());
  Entity camera;
  const CameraPathCurve* path = activeCameraPath(engine->registry(), &camera);
  ASSERT_NE(path, nullptr);
  EXPECT_TRUE(findPathObstructions(engine->registry(), *path, pathFrameTimes(*path, 30.0), 24.0f).empty());
}

struct UnderTerrainFrame {
  FrameImage image;
  double flagged = -1.0;  // the camera/insideSolid counter
  vec3 expected{0.0f};    // the rock's albedo lit by sky and sun as if facing up
  bool uniform = true;
};

UnderTerrainFrame renderAtHeight(float height) {
  Registry r = hillScene();
  r.emplace<Sun>(r.create(), Sun{});
  r.emplace<Sky>(r.create(), Sky{});
  const Entity cam = r.create();
  const vec3 eye(0.0f, height, 150.0f);  // the cone's surface is at 62.5 m here
  r.emplace<Transform>(cam, Transform{eye, lookAtRotation(eye, vec3(0.0f, 60.0f, 0.0f)), vec3(1.0f)});
  r.emplace<Camera>(cam, Camera{50.0f, 0.5f, 10000.0f});
  std::unique_ptr<Engine> engine = createEngine(std::move(r));
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  engine->update(FrameTime{}, profiler);
  engine->prepareView(FrameTime{}, 32, 18, profiler);
  FrameDescription frame = engine->extract(FrameTime{}, 32, 18, profiler);
  UnderTerrainFrame out;
  Renderer renderer;
  EXPECT_TRUE(renderer.render(frame, out.image, profiler).ok());
  profiler.endFrame();
  for (const ProfileCounter& c : profiler.lastFrame()->counters)
    if (c.name == "camera/insideSolid") out.flagged = c.value;
  const vec3 up(0.0f, 1.0f, 0.0f);
  const vec3 irradiance = frame.sky.irradiance(up) + frame.sun.irradiance * frame.sun.directionToSun.y;
  out.expected = TerrainMaterial{}.rock * irradiance * (1.0f / kPi);
  for (const vec3& c : out.image.color) out.uniform = out.uniform && c == out.image.color[0];
  return out;
}

TEST(CameraUnderTerrain, RendersAsRockAndIsFlagged) {
  const UnderTerrainFrame under = renderAtHeight(40.0f);
  EXPECT_EQ(under.flagged, 1.0);
  EXPECT_TRUE(under.uniform);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(under.image.color[0][c], under.expected[c], 1e-6f * under.expected[c]);
  for (float d : under.image.depth) EXPECT_EQ(d, 0.5f);  // the near plane
  // Positive control: 30 m above the surface it is an ordinary frame.
  const UnderTerrainFrame above = renderAtHeight(92.5f);
  EXPECT_EQ(above.flagged, 0.0);
  EXPECT_FALSE(above.uniform);
}

}  // namespace
}  // namespace nimbus
