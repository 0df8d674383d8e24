#include "nimbus/content/builtin_scenes.h"

#include <string_view>

#include "nimbus/content/procedural_ground.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/gltf.h"
#include "nimbus/engine/primitives.h"

namespace nimbus {

namespace embedded {
extern const std::string_view kBoxTexturedGltf;
}

namespace {

Entity named(Registry& r, const std::string& name) {
  const Entity e = r.create();
  r.emplace<Name>(e, Name{name});
  return e;
}

void place(Registry& r, Entity e, const vec3& position, const vec3& scale, const quat& rotation = quat(1, 0, 0, 0)) {
  r.emplace<Transform>(e, Transform{position, rotation, scale});
}

}  // namespace

Registry makeDefaultScene() {
  Registry r;
  GroundParams ground;
  ground.sizeMetres = 1600.0f;
  ground.cells = 400;
  auto h = [&](float x, float z) { return groundHeight(ground, x, z); };

  {
    const Entity e = named(r, "sun");
    Sun sun;
    const float el = glm::radians(32.0f), az = glm::radians(215.0f);
    sun.direction = vec3(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
    sun.color = vec3(1.0f, 0.93f, 0.82f);
    sun.intensity = 4.0f;
    r.emplace<Sun>(e, sun);
    Sky sky;
    sky.intensity = 0.8f;
    r.emplace<Sky>(named(r, "sky"), sky);
  }
  {
    const Entity e = named(r, "ground");
    r.emplace<Mesh>(e, Mesh{makeGroundMesh(ground)});
  }
  {
    // Cesium's textured box, compiled into the binary (content/assets/LICENSES.md).
    Result<std::shared_ptr<MeshAsset>> box =
        loadGltfFromMemory(std::string(embedded::kBoxTexturedGltf), "BoxTextured.gltf (built in)");
    NIMBUS_CHECK_MSG(box.ok(), box.error().format());
    const Entity e = named(r, "cesium box");
    place(r, e, vec3(6.0f, h(6.0f, -4.0f) + 2.5f, -4.0f), vec3(5.0f),
          glm::angleAxis(glm::radians(30.0f), vec3(0, 1, 0)));
    r.emplace<Mesh>(e, Mesh{*box});
  }
  struct Ball {
    vec3 xz;  // x, radius, z
    vec3 color;
  };
  const Ball balls[] = {{{-8.0f, 3.0f, 2.0f}, {0.75f, 0.18f, 0.12f}},
                        {{-2.0f, 1.6f, 9.0f}, {0.85f, 0.75f, 0.25f}},
                        {{14.0f, 2.2f, 6.0f}, {0.15f, 0.35f, 0.75f}}};
  for (const Ball& b : balls) {
    const Entity e = named(r, "sphere");
    place(r, e, vec3(b.xz.x, h(b.xz.x, b.xz.z) + b.xz.y * 0.9f, b.xz.z), vec3(2.0f * b.xz.y));
    r.emplace<Mesh>(e, Mesh{makeSphereMesh(vec4(b.color, 1.0f), 64)});
  }
  for (int i = 0; i < 5; ++i) {
    const float a = glm::radians(40.0f + 28.0f * float(i));
    const vec3 p(28.0f * std::cos(a), 0.0f, -28.0f * std::sin(a));
    const float height = 6.0f + 3.0f * float(i % 3);
    const Entity e = named(r, "column");
    place(r, e, vec3(p.x, h(p.x, p.z) + 0.5f * height - 0.5f, p.z), vec3(1.6f, height, 1.6f));
    r.emplace<Mesh>(e, Mesh{makeBoxMesh(vec4(0.78f, 0.74f, 0.68f, 1.0f))});
  }
  {
    // Ground fog in the valley: a homogeneous box, lit by an emission that
    // stands for scattered sky light (a thick layer shows emission / sigmaT).
    const Entity e = named(r, "valley fog");
    place(r, e, vec3(-6.0f, h(-6.0f, 0.0f) - 1.0f, 0.0f), vec3(70.0f, 8.0f, 150.0f));
    HomogeneousMedium fog;
    fog.sigmaT = 0.014f;
    fog.emission = fog.sigmaT * vec3(0.55f, 0.6f, 0.68f);
    r.emplace<HomogeneousMedium>(e, fog);
  }
  {
    const Entity e = named(r, "camera");
    Camera cam;
    cam.verticalFovDegrees = 50.0f;
    cam.nearPlane = 0.1f;
    cam.farPlane = 2000.0f;
    r.emplace<Camera>(e, cam);
    // Orbit from high above, sweeping round and down into the fog layer.
    std::vector<CameraKeyframe> keys;
    const vec3 target(0.0f, h(0.0f, 0.0f) + 2.0f, 0.0f);
    for (int i = 0; i <= 6; ++i) {
      const float u = float(i) / 6.0f;
      const float a = glm::radians(-60.0f + 150.0f * u);
      const float radius = 62.0f - 30.0f * u;
      const float x = radius * std::sin(a), z = radius * std::cos(a);
      const float y = h(x, z) + 24.0f - 21.0f * u;
      keys.push_back(CameraKeyframe{2.0 * i, vec3(x, y, z), std::nullopt, target + vec3(0.0f, -2.0f * u, 0.0f)});
    }
    Result<CameraPathCurve> curve = CameraPathCurve::create(std::move(keys), "default scene");
    NIMBUS_CHECK_MSG(curve.ok(), curve.error().format());
    r.emplace<CameraPath>(e, CameraPath{std::make_shared<CameraPathCurve>(std::move(curve).value())});
    const CameraPose start = r.get<CameraPath>(e).curve->evaluate(0.0);
    r.emplace<Transform>(e, Transform{start.position, start.rotation, vec3(1.0f)});
  }
  return r;
}

std::vector<BuiltinSceneInfo> builtinScenes() {
  std::vector<BuiltinSceneInfo> out = {
      {"default", "rolling ground, glTF and primitive meshes, sun and sky, a fog box, a 12 s camera path"}};
  for (const MediaTestCase c : allMediaTestCases()) out.push_back({mediaTestCaseName(c), mediaTestCaseDescription(c)});
  return out;
}

Result<Registry> makeBuiltinScene(const std::string& name) {
  if (name == "default") return makeDefaultScene();
  for (const MediaTestCase c : allMediaTestCases())
    if (name == mediaTestCaseName(c)) return makeMediaTestScene(c).registry;
  std::string list;
  for (const BuiltinSceneInfo& s : builtinScenes()) list += (list.empty() ? "" : ", ") + s.name;
  return Error("", "", "unknown built-in scene '" + name + "' (known: " + list + ")");
}

}  // namespace nimbus
