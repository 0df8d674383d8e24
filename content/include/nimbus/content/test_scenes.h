// Small named scenes with known answers, shared by tests, benchmarks and
// examples (OSPRay's ospray_testing builders). Each comes with the numbers
// needed to compute its image analytically.
//
// All media test scenes: camera at the origin looking down -Z (fov 40
// degrees, near 0.05 m), no sun, and a constant sky of radiance
// `skyRadiance` in every direction, so a Lambert wall of albedo a has
// radiance a * skyRadiance wherever it is.
#pragma once

#include <string>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/math.h"

namespace nimbus {

enum class MediaTestCase {
  BoxInFrontOfMesh,  // a box between the camera and a wall
  MeshInsideBox,     // the wall cuts through the box
  OverlappingBoxes,  // two boxes overlapping along the view direction
  CameraInsideBox,   // the camera sits inside the box
};

struct BoxSpec {
  vec3 min{0.0f};
  vec3 max{0.0f};
  float sigmaT = 0.0f;  // per metre
  vec3 emission{0.0f};  // radiance per metre
};

struct MediaTestScene {
  Registry registry;
  vec3 skyRadiance{0.0f};
  float wallZ = 0.0f;         // the wall is the plane z = wallZ, facing +Z, 60 m square
  vec3 wallRadiance{0.0f};    // albedo * skyRadiance
  std::vector<BoxSpec> boxes;
  float fovDegrees = 40.0f;
  float nearPlane = 0.05f;
};

std::vector<MediaTestCase> allMediaTestCases();
std::string mediaTestCaseName(MediaTestCase c);         // e.g. "media-box-in-front"
std::string mediaTestCaseDescription(MediaTestCase c);
MediaTestScene makeMediaTestScene(MediaTestCase c);

}  // namespace nimbus
