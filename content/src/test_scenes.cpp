#include "nimbus/content/test_scenes.h"

#include "nimbus/content/clouds.h"
#include "nimbus/content/path_check.h"
#include "nimbus/content/procedural_ground.h"
#include "nimbus/content/terrain_sources.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/check.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/primitives.h"

namespace nimbus {

std::vector<MediaTestCase> allMediaTestCases() {
  return {MediaTestCase::BoxInFrontOfMesh, MediaTestCase::MeshInsideBox, MediaTestCase::OverlappingBoxes,
          MediaTestCase::CameraInsideBox};
}

std::string mediaTestCaseName(MediaTestCase c) {
  switch (c) {
    case MediaTestCase::BoxInFrontOfMesh: return "media-box-in-front";
    case MediaTestCase::MeshInsideBox: return "media-mesh-inside";
    case MediaTestCase::OverlappingBoxes: return "media-overlap";
    case MediaTestCase::CameraInsideBox: return "media-camera-inside";
  }
  return "?";
}

std::string mediaTestCaseDescription(MediaTestCase c) {
  switch (c) {
    case MediaTestCase::BoxInFrontOfMesh: return "analytic: a homogeneous box in front of a wall";
    case MediaTestCase::MeshInsideBox: return "analytic: a wall cutting through a homogeneous box";
    case MediaTestCase::OverlappingBoxes: return "analytic: two overlapping homogeneous boxes";
    case MediaTestCase::CameraInsideBox: return "analytic: the camera inside a homogeneous box";
  }
  return "?";
}

MediaTestScene makeMediaTestScene(MediaTestCase c) {
  MediaTestScene s;
  s.skyRadiance = vec3(0.5f, 0.6f, 0.7f);
  const vec3 albedo(0.6f, 0.5f, 0.4f);
  switch (c) {
    case MediaTestCase::BoxInFrontOfMesh:
      s.wallZ = -10.0f;
      s.boxes = {{vec3(-1.5f, -1.0f, -5.0f), vec3(1.5f, 1.0f, -3.0f), 0.4f, vec3(0.3f, 0.2f, 0.1f)}};
      break;
    case MediaTestCase::MeshInsideBox:
      s.wallZ = -4.0f;
      s.boxes = {{vec3(-1.5f, -1.0f, -6.0f), vec3(1.5f, 1.0f, -2.0f), 0.3f, vec3(0.1f, 0.2f, 0.3f)}};
      break;
    case MediaTestCase::OverlappingBoxes:
      s.wallZ = -12.0f;
      s.boxes = {{vec3(-2.0f, -1.2f, -7.0f), vec3(1.0f, 1.2f, -2.0f), 0.35f, vec3(0.2f, 0.1f, 0.05f)},
                 {vec3(-1.0f, -0.8f, -9.0f), vec3(2.0f, 0.8f, -4.0f), 0.6f, vec3(0.02f, 0.1f, 0.3f)}};
      break;
    case MediaTestCase::CameraInsideBox:
      s.wallZ = -10.0f;
      s.boxes = {{vec3(-4.0f, -3.0f, -6.0f), vec3(4.0f, 3.0f, 2.0f), 0.25f, vec3(0.1f, 0.1f, 0.12f)}};
      break;
  }
  s.wallRadiance = albedo * s.skyRadiance;

  Registry& r = s.registry;
  const Entity cam = r.create();
  r.emplace<Name>(cam, Name{"camera"});
  r.emplace<Transform>(cam, Transform{});
  r.emplace<Camera>(cam, Camera{s.fovDegrees, s.nearPlane, 1000.0f});

  const Entity sky = r.create();
  Sky constant;
  constant.zenithColor = constant.horizonColor = constant.groundColor = s.skyRadiance;
  constant.sunGlow = 0.0f;
  r.emplace<Sky>(sky, constant);

  const Entity wall = r.create();
  r.emplace<Name>(wall, Name{"wall"});
  r.emplace<Transform>(wall, Transform{vec3(0.0f, 0.0f, s.wallZ), glm::angleAxis(glm::radians(90.0f), vec3(1, 0, 0)),
                                       vec3(60.0f)});
  r.emplace<Mesh>(wall, Mesh{makePlaneMesh(vec4(albedo, 1.0f), 1)});

  for (const BoxSpec& b : s.boxes) {
    const Entity e = r.create();
    r.emplace<Name>(e, Name{"box"});
    r.emplace<Transform>(e, Transform{0.5f * (b.min + b.max), quat(1, 0, 0, 0), b.max - b.min});
    r.emplace<HomogeneousMedium>(e, HomogeneousMedium{b.sigmaT, b.emission});
  }
  return s;
}

// ================================================================ clouds

namespace {

std::shared_ptr<CloudField> copyField(const CloudField& f) {
  auto copy = std::make_shared<CloudField>(f);
  copy->touch();
  return copy;
}

// The densest lattice point (first in index order among equals).
glm::ivec3 densestPoint(const CloudField& f) {
  size_t best = 0;
  for (size_t i = 1; i < f.density().size(); ++i)
    if (f.density()[i] > f.density()[best]) best = i;
  const glm::ivec3 n = f.dims();
  return glm::ivec3(int(best % size_t(n.x)), int(best / size_t(n.x) % size_t(n.y)), int(best / (size_t(n.x) * size_t(n.y))));
}

void addSunAndSky(Registry& r) {
  Sun sun;
  const float el = glm::radians(35.0f), az = glm::radians(150.0f);
  sun.direction = vec3(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
  sun.intensity = 4.0f;
  r.emplace<Sun>(r.create(), sun);
  Sky sky;
  sky.intensity = 0.8f;
  r.emplace<Sky>(r.create(), sky);
}

}  // namespace

std::vector<CloudTestCase> allCloudTestCases() {
  return {CloudTestCase::Outside, CloudTestCase::Inside, CloudTestCase::NearPlane, CloudTestCase::MeshInside};
}

std::string cloudTestCaseName(CloudTestCase c) {
  switch (c) {
    case CloudTestCase::Outside: return "cloud-outside";
    case CloudTestCase::Inside: return "cloud-inside";
    case CloudTestCase::NearPlane: return "cloud-near-plane";
    case CloudTestCase::MeshInside: return "cloud-mesh-inside";
  }
  return "?";
}

std::shared_ptr<const CloudField> cloudTestField() {
  static const std::shared_ptr<const CloudField> field = [] {
    ProceduralCloudParams p;
    p.dims = glm::ivec3(65, 17, 65);
    p.cellSize = 10.0f;
    p.seed = 7;
    p.coverage = 0.75f;
    Result<std::shared_ptr<CloudField>> f = makeCumulusField(p);
    NIMBUS_CHECK_MSG(f.ok(), f.error().format());
    return std::shared_ptr<const CloudField>(*f);
  }();
  return field;
}

CloudTestScene makeCloudTestScene(CloudTestCase c, CloudRenderMode mode) {
  CloudTestScene s;
  Registry& r = s.registry;
  addSunAndSky(r);
  const std::shared_ptr<const CloudField> shared = cloudTestField();
  s.cloud = r.create();
  r.emplace<Name>(s.cloud, Name{"cloud"});
  r.emplace<Transform>(s.cloud, Transform{});
  Cloud cloud;
  cloud.field = copyField(*shared);
  cloud.render = mode;
  cloud.extinction = 0.03f;
  r.emplace<Cloud>(s.cloud, std::move(cloud));

  const vec3 dense = shared->indexToCloud(vec3(densestPoint(*shared)));
  vec3 eye(-520.0f, 260.0f, 560.0f), target(0.0f);
  Camera camera{45.0f, 0.5f, 5000.0f};
  switch (c) {
    case CloudTestCase::Outside:
    case CloudTestCase::MeshInside:
      break;
    case CloudTestCase::Inside:
      eye = dense;
      target = dense + vec3(200.0f, -10.0f, -120.0f);
      break;
    case CloudTestCase::NearPlane:
      eye = dense - vec3(20.0f, 0.0f, -12.0f);
      target = dense + vec3(200.0f, -10.0f, -120.0f);
      camera.nearPlane = 30.0f;
      break;
  }
  if (c == CloudTestCase::MeshInside) {
    const Entity box = r.create();
    r.emplace<Name>(box, Name{"box in the cloud"});
    r.emplace<Transform>(box, Transform{dense, quat(1, 0, 0, 0), vec3(60.0f, 200.0f, 60.0f)});
    r.emplace<Mesh>(box, Mesh{makeBoxMesh(vec4(0.6f, 0.55f, 0.5f, 1.0f))});
  }
  s.camera = r.create();
  r.emplace<Name>(s.camera, Name{"camera"});
  r.emplace<Camera>(s.camera, camera);
  r.emplace<Transform>(s.camera, Transform{eye, lookAtRotation(eye, target), vec3(1.0f)});
  return s;
}

CloudTestScene makeCloudFlythroughScene(glm::ivec3 dims, double seconds) {
  CloudTestScene s;
  Registry& r = s.registry;
  addSunAndSky(r);
  ProceduralCloudParams p;
  p.dims = dims;
  p.cellSize = 20.0f * 512.0f / float(std::max(dims.x - 1, 1));  // the same 10 km at any resolution
  p.seed = 3;
  p.coverage = 0.5f;
  Result<std::shared_ptr<CloudField>> field = makeCumulusField(p);
  NIMBUS_CHECK_MSG(field.ok(), field.error().format());
  const CloudField& f = **field;
  const vec3 centre(0.0f, 1200.0f, 0.0f);
  s.cloud = r.create();
  r.emplace<Name>(s.cloud, Name{"cumulus field"});
  r.emplace<Transform>(s.cloud, Transform{centre, quat(1, 0, 0, 0), vec3(1.0f)});
  const vec3 dense = centre + f.indexToCloud(vec3(densestPoint(f)));
  Cloud cloud;
  cloud.field = *field;
  r.emplace<Cloud>(s.cloud, std::move(cloud));
  // Approach low over the ground, through the densest cloud, out above the layer.
  const float top = centre.y + 0.5f * f.extent().y;
  // Fly towards the field's middle, so the flight stays over the clouds.
  const vec2 towardsMiddle = -vec2(dense.x, dense.z);
  const vec3 dir = glm::length(towardsMiddle) > 500.0f ? glm::normalize(vec3(towardsMiddle.x, 0.0f, towardsMiddle.y))
                                                        : vec3(1.0f, 0.0f, 0.0f);
  const double T = seconds;
  std::vector<CameraKeyframe> keys = {
      {0.0, dense - 4000.0f * dir + vec3(0.0f, -500.0f, 0.0f), std::nullopt, dense},
      {0.35 * T, dense - 900.0f * dir + vec3(0.0f, -100.0f, 0.0f), std::nullopt, dense + 400.0f * dir},
      {0.5 * T, dense, std::nullopt, dense + 800.0f * dir + vec3(0.0f, 150.0f, 0.0f)},
      {0.7 * T, dense + 1200.0f * dir + vec3(0.0f, top + 250.0f - dense.y, 0.0f), std::nullopt, dense + 3000.0f * dir + vec3(0.0f, top - dense.y, 0.0f)},
      {T, dense + 3500.0f * dir + vec3(0.0f, top + 600.0f - dense.y, 0.0f), std::nullopt, dense + 6000.0f * dir + vec3(0.0f, top - 200.0f - dense.y, 0.0f)}};
  auto curve = CameraPathCurve::create(std::move(keys), "cloud flythrough");
  NIMBUS_CHECK_MSG(curve.ok(), curve.error().format());
  {
    GroundParams ground;
    ground.sizeMetres = 30000.0f;
    ground.cells = 300;
    ground.heightMetres = 120.0f;
    ground.featureMetres = 4000.0f;
    const Entity g = r.create();
    r.emplace<Name>(g, Name{"ground"});
    r.emplace<Mesh>(g, Mesh{makeGroundMesh(ground)});
  }
  s.camera = r.create();
  r.emplace<Name>(s.camera, Name{"camera"});
  r.emplace<Camera>(s.camera, Camera{50.0f, 1.0f, 40000.0f});
  r.emplace<CameraPath>(s.camera, CameraPath{std::make_shared<CameraPathCurve>(std::move(curve).value())});
  const CameraPose start = r.get<CameraPath>(s.camera).curve->evaluate(0.0);
  r.emplace<Transform>(s.camera, Transform{start.position, start.rotation, vec3(1.0f)});
  return s;
}

TerrainTestScene makeTerrainFlythroughScene(int size, double seconds) {
  TerrainTestScene s;
  Registry& r = s.registry;
  addSunAndSky(r);
  ProceduralTerrainParams p;
  p.size = size;
  p.spacing = 10.0f * 2048.0f / float(size - 1);  // the same 20.5 km at any resolution
  p.height = 1500.0f;
  p.seed = 7;
  auto made = makeProceduralTerrain(p);
  NIMBUS_CHECK_MSG(made.ok(), made.error().format());
  const HeightField& f = **made;
  const float half = 0.5f * f.extent().x;  // square: p.spacing on both axes
  // The lowest sample in the middle third: the valley to descend into.
  float lowest = INFINITY;
  vec3 valley(0.0f);
  for (int j = size / 3; j < 2 * size / 3; ++j)
    for (int i = size / 3; i < 2 * size / 3; ++i)
      if (f.at(i, j) < lowest) {
        lowest = f.at(i, j);
        valley = vec3(float(i) * p.spacing - half, lowest, float(j) * p.spacing - half);
      }
  const float fogTop = lowest + 90.0f;
  s.terrain = r.create();
  r.emplace<Name>(s.terrain, Name{"terrain"});
  r.emplace<Transform>(s.terrain, Transform{});
  Terrain t;
  t.field = *made;
  r.emplace<Terrain>(s.terrain, std::move(t));
  GroundFog fog;
  fog.valleyLevel = fogTop;
  fog.extinction = 0.012f;
  r.emplace<GroundFog>(s.terrain, fog);
  const vec3 dir = glm::length(vec2(valley.x, valley.z)) > 100.0f ? -glm::normalize(vec3(valley.x, 0.0f, valley.z))
                                                                  : vec3(0.0f, 0.0f, -1.0f);
  const double T = seconds;
  const float top = f.maxHeight();
  std::vector<CameraKeyframe> keys = {
      {0.0, valley - 6000.0f * dir + vec3(0.0f, top + 600.0f - valley.y, 0.0f), std::nullopt, valley},
      {0.4 * T, valley - 2500.0f * dir + vec3(0.0f, top + 200.0f - valley.y, 0.0f), std::nullopt, valley},
      {0.7 * T, valley - 400.0f * dir + vec3(0.0f, fogTop + 40.0f - valley.y, 0.0f), std::nullopt,
       valley + 600.0f * dir + vec3(0.0f, fogTop - 20.0f - valley.y, 0.0f)},
      {T, valley + 300.0f * dir + vec3(0.0f, fogTop - 40.0f - valley.y, 0.0f), std::nullopt,
       valley + 2500.0f * dir + vec3(0.0f, fogTop - 40.0f - valley.y, 0.0f)}};
  auto curve = CameraPathCurve::create(std::move(keys), "terrain flythrough");
  NIMBUS_CHECK_MSG(curve.ok(), curve.error().format());
  // The keys are placed by eye; the ground between them is not.
  curve = clampPathAboveTerrain(r, *curve, kPathClearance);
  s.camera = r.create();
  r.emplace<Name>(s.camera, Name{"camera"});
  Camera cam;
  cam.verticalFovDegrees = 50.0f;
  cam.nearPlane = 0.5f;
  cam.farPlane = 40000.0f;
  r.emplace<Camera>(s.camera, cam);
  r.emplace<CameraPath>(s.camera, CameraPath{std::make_shared<CameraPathCurve>(std::move(curve).value())});
  const CameraPose start = r.get<CameraPath>(s.camera).curve->evaluate(0.0);
  r.emplace<Transform>(s.camera, Transform{start.position, start.rotation, vec3(1.0f)});
  return s;
}

}  // namespace nimbus
