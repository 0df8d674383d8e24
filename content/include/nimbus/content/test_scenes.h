// Small named scenes with known answers, shared by tests, benchmarks and
// examples (OSPRay's ospray_testing builders). Each comes with the numbers
// needed to compute its image analytically.
//
// All media test scenes: camera at the origin looking down -Z (fov 40
// degrees, near 0.05 m), no sun, and a constant sky of radiance
// `skyRadiance` in every direction, so a Lambert wall of albedo a has
// radiance a * skyRadiance wherever it is.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/math.h"
#include "nimbus/clouds/cloud.h"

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

// ---------------------------------------------------------------- clouds
// A small procedural cumulus (65 x 17 x 65 points, 10 m cells: 640 x 160 x
// 640 m, octree roots of 16 cells) centred on the origin, with a sun, a
// constant sky and a camera; the cases differ in where the camera is.
enum class CloudTestCase {
  Outside,    // 700 m away, the whole cloud in view
  Inside,     // at the densest point, looking along the cloud
  NearPlane,  // inside, with a 30 m near plane that cuts through dense cloud
  MeshInside, // outside, with an opaque box standing inside the cloud
};
std::vector<CloudTestCase> allCloudTestCases();
std::string cloudTestCaseName(CloudTestCase c);  // e.g. "cloud-inside"

// The shared field (made once, deterministic).
std::shared_ptr<const CloudField> cloudTestField();

struct CloudTestScene {
  Registry registry;
  Entity cloud;   // holds the Cloud component (mode, accuracy: change them there)
  Entity camera;
};
// The cloud gets its own copy of the field (lighting writes into it).
CloudTestScene makeCloudTestScene(CloudTestCase c, CloudRenderMode mode = CloudRenderMode::Projected);

// The paper's configuration (004 Sec. 6): a 513 x 65 x 513 cumulus field
// (dims [513, 65, 513] with y up, 20 m cells: 10 x 1.3 x 10 km) 1.2 km
// above the origin, and a camera path of `seconds` that flies towards the
// clouds, through one, and out above them.
CloudTestScene makeCloudFlythroughScene(glm::ivec3 dims = {513, 65, 513}, double seconds = 20.0);

// Paper 004 Sec. 6's terrain: a size^2 procedural height field (10 m
// samples at 2049) with ground fog filling its valleys to 90 m above the
// lowest valley floor, sun and sky, and a camera path of `seconds` that
// flies over the mountains, descends into the fog of a valley and along it.
struct TerrainTestScene {
  Registry registry;
  Entity terrain;  // holds Terrain and GroundFog (change the knobs there)
  Entity camera;
};
TerrainTestScene makeTerrainFlythroughScene(int size = 2049, double seconds = 20.0);

}  // namespace nimbus
