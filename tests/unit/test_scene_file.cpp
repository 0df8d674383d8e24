// Scene files: a good file loads with the right components; a table of bad
// files each fails with a message naming the file and the JSON pointer.
#include <gtest/gtest.h>

#include "nimbus/engine/components.h"
#include "nimbus/engine/scene_file.h"
#include "test_support.h"

namespace nimbus {
namespace {

SceneSchema schema() {
  SceneSchema s;
  registerEngineComponents(s);
  return s;
}

TEST(SceneFile, LoadsEntitiesWithComponents) {
  const auto dir = test::outputDir("scene_file_good");
  test::writeFile(dir / "path.json", R"({"format": "nimbus-camera-path", "version": 1, "keyframes": [
      {"time": 0, "position": [0, 2, 10], "lookAt": [0, 0, 0]},
      {"time": 2, "position": [5, 2, 8], "lookAt": [0, 0, 0]}]})");
  const std::string rel = std::filesystem::relative(test::assetPath("Box.gltf"), dir).string();
  const std::string text = R"({
    "format": "nimbus-scene", "version": 1,
    // comments are allowed
    "entities": [
      {"name": "cam", "transform": {"position": [0, 2, 10], "lookAt": [0, 0, 0]},
       "camera": {"fov": 40, "near": 0.1, "far": 500}, "cameraPath": {"file": "path.json"}},
      {"sun": {"elevationDegrees": 30, "azimuthDegrees": 90, "intensity": 2}},
      {"sky": {"zenithColor": [0.1, 0.2, 0.5]}},
      {"name": "box", "transform": {"position": [0, 0.5, 0], "scale": 2}, "mesh": {"gltf": ")" + rel + R"("}},
      {"name": "box2", "transform": {"scale": [1, 2, 3], "eulerDegrees": [0, 90, 0]}, "mesh": {"gltf": ")" + rel + R"("}},
      {"name": "ball", "mesh": {"primitive": "sphere", "segments": 12, "color": [1, 0, 0]}},
      {"name": "floor", "mesh": {"primitive": "plane", "subdivisions": 4, "checker": {"cells": 4}}},
      {"name": "fog", "transform": {"scale": [10, 2, 10]}, "homogeneousMedium": {"sigmaT": 0.2, "emission": [0.1, 0.1, 0.1]}},
      {"name": "inline path", "transform": {}, "cameraPath": {"keyframes": [{"time": 0, "position": [0,0,0], "rotation": [0,0,0,1]}]}}
    ]})";
  test::writeFile(dir / "scene.json", text);
  auto r = loadScene(dir / "scene.json", schema());
  ASSERT_TRUE(r.ok()) << r.error().format();
  Registry& reg = *r;
  EXPECT_EQ(reg.entityCount(), 9u);
  EXPECT_EQ(reg.count<Camera>(), 1u);
  EXPECT_EQ(reg.count<Mesh>(), 4u);
  EXPECT_EQ(reg.count<CameraPath>(), 2u);
  const Entity cam = reg.view<Camera>().front();
  EXPECT_FLOAT_EQ(reg.get<Camera>(cam).verticalFovDegrees, 40.0f);
  EXPECT_NEAR(reg.get<CameraPath>(cam).curve->duration(), 2.0, 1e-12);
  const Entity sun = reg.view<Sun>().front();
  EXPECT_NEAR(reg.get<Sun>(sun).direction.y, 0.5f, 1e-6f);
  EXPECT_NEAR(reg.get<Sun>(sun).direction.x, std::cos(glm::radians(30.0f)), 1e-6f);
  // The same glTF file is loaded once and shared.
  std::vector<const MeshAsset*> assets;
  reg.view<Mesh>().each([&](Entity, Mesh& m) { assets.push_back(m.asset.get()); });
  EXPECT_EQ(assets[0], assets[1]);
  reg.view<Mesh, Name>().each([&](Entity, Mesh& m, Name& n) {
    if (n.value == "floor") {
      EXPECT_TRUE(m.asset->materials[0].baseColorTexture);
    }
  });
  const Entity fog = reg.view<HomogeneousMedium>().front();
  EXPECT_FLOAT_EQ(reg.get<HomogeneousMedium>(fog).sigmaT, 0.2f);
  EXPECT_EQ(reg.get<Transform>(fog).scale, vec3(10, 2, 10));
}

struct BadScene {
  const char* entities;  // the "entities" array text, or a whole file when it starts with '!'
  const char* fragment;  // expected in the error text
};

TEST(SceneFile, BadFilesGiveMessagesWithFileAndPointer) {
  const BadScene cases[] = {
      {R"([{"camera": {"fov": "wide"}}])", "scene.json: /entities/0/camera/fov: expected a number, got a string"},
      {R"([{}, {}, {}, {"camera": {"fov": 0}}])", "scene.json: /entities/3/camera/fov: must be in (0, 180), got 0"},
      {R"([{"camera": {"near": 1, "far": 0.5}}])", "/entities/0/camera/far: must be greater than near"},
      {R"([{"camra": {}}])", "/entities/0/camra: unknown component 'camra'; did you mean 'camera'?"},
      {R"([{"camera": {"fov": 40, "fob": 3}}])", "/entities/0/camera/fob: unknown key 'fob'; did you mean 'fov'?"},
      {R"([{"transform": {"position": [1, 2]}}])", "/entities/0/transform/position: expected an array of 3 numbers, got an array of 2"},
      {R"([{"transform": {"position": [1, "a", 3]}}])", "/entities/0/transform/position/1: expected a finite number"},
      {R"([{"transform": {"scale": 0}}])", "/entities/0/transform/scale: must be a positive number"},
      {R"([{"transform": {"rotation": [0, 0, 0, 0]}}])", "/entities/0/transform/rotation: quaternion [x, y, z, w] must not be zero"},
      {R"([{"transform": {"lookAt": [0, 0, 0]}}])", "/entities/0/transform/lookAt: target coincides with the position"},
      {R"([{"sun": {"direction": [0, 0, 0]}}])", "/entities/0/sun/direction: must not be the zero vector"},
      {R"([{"sun": {"color": [1, -1, 1]}}])", "/entities/0/sun/color: components must be >= 0"},
      {R"([{"mesh": {"gltf": "missing.gltf"}}])", "/entities/0/mesh/gltf: "},
      {R"([{"mesh": {"primitive": "cone"}}])", "/entities/0/mesh/primitive: unknown value 'cone' (expected one of: box, sphere, plane)"},
      {R"([{"mesh": {}}])", "/entities/0/mesh: give exactly one of 'gltf'"},
      {R"([{"homogeneousMedium": {"sigmaT": -1}}])", "/entities/0/homogeneousMedium/sigmaT: must be in [0, 1e+30], got -1"},
      {R"([{"cameraPath": {"file": "nope.json"}}])", "/entities/0/cameraPath/file: "},
      {R"([{"cameraPath": {"keyframes": [{"time": 0, "position": [0,0,0]}]}}])", "/entities/0/cameraPath/keyframes/0: missing key 'lookAt'"},
      {R"([{"name": 3}])", "/entities/0/name: expected a string, got a number"},
      {R"([3])", "/entities/0: expected an object, got a number"},
      {R"({"a": 1})", "scene.json: /entities: expected an array, got an object"},
      {"!{\"entities\": []", "scene.json: line 1, column 16"},
      {"!{\"entity\": []}", "scene.json: /entity: unknown key 'entity'"},
      {"!{\"version\": 2, \"entities\": []}", "scene.json: /version: must be in [1, 1], got 2"},
      {"![]", "scene.json: /: expected an object, got an array"},
  };
  const auto dir = test::outputDir("scene_file_bad");
  for (const BadScene& c : cases) {
    const std::string text = c.entities[0] == '!' ? std::string(c.entities + 1)
                                                   : std::string(R"({"entities": )") + c.entities + "}";
    auto r = parseScene(text, "scene.json", dir, schema());
    ASSERT_FALSE(r.ok()) << text;
    const std::string message = r.error().format();
    EXPECT_NE(message.find(c.fragment), std::string::npos) << "expected '" << c.fragment << "' in:\n" << message;
  }
}

TEST(SceneFile, ReportsEveryProblemAtOnce) {
  auto r = parseScene(R"({"entities": [{"camera": {"fov": "x"}}, {"sun": {"intensity": -2}}, {"skyy": {}}]})",
                      "scene.json", ".", schema());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().diagnostics().size(), 3u) << r.error().format();
}

TEST(SceneFile, MissingFile) {
  auto r = loadScene("/no/such/scene.json", schema());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().format().find("/no/such/scene.json: no such file"), std::string::npos);
}

}  // namespace
}  // namespace nimbus
