#include "nimbus/content/test_scenes.h"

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

}  // namespace nimbus
