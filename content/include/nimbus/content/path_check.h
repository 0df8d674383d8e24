// Where a camera path takes the camera into the ground: under a terrain's
// surface or inside a mesh (docs/scene-format.md, "Camera paths").
//
// A camera below a height field sees its underside, which no scene means to
// show, so front ends check the path once per run (`nimbus render`, `bench`,
// the editor warn; `nimbus info --path` lists what it finds) and the
// renderer shows such frames as rock (FrameDescription::insideSolid). Inside
// ground fog is fine: the fog descent is a use case.
#pragma once

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/ecs.h"

namespace nimbus {

// One stretch of sampled times during which the camera is inside something.
struct PathObstruction {
  std::string what;          // "terrain 'mountains'", "mesh 'crate'"
  bool terrain = false;      // under a terrain (else inside a mesh)
  double from = 0.0, to = 0.0;  // first and last sampled time inside (seconds, scene time)
  size_t samples = 0;        // sampled times inside
  float deepest = 0.0f;      // terrain: metres below its surface at the worst sample (negative: above, within the clearance); meshes: 0
};

// The scene time of every frame of a `fps` rendering of the path (its start,
// then every 1/fps, and its end).
std::vector<double> pathFrameTimes(const CameraPathCurve& path, double fps = 30.0);

// The path's camera at each of `times`: stretches under a terrain or inside
// a mesh of the registry, in time order per thing; a camera less than
// `clearance` metres above a surface counts as under it (for meshes: the
// point `clearance` below the camera is tested). Meshes on the camera's own
// entity are ignored.
std::vector<PathObstruction> findPathObstructions(const Registry& registry, const CameraPathCurve& path,
                                                  const std::vector<double>& times, float clearance = 0.0f,
                                                  Entity camera = Entity{});

// The active camera's path (first entity with Camera and Transform), or nullptr.
const CameraPathCurve* activeCameraPath(const Registry& registry, Entity* camera = nullptr);

// Metres the built-in scenes' cameras keep above their terrain.
constexpr float kPathClearance = 10.0f;

// The highest terrain surface of the registry at world (x, z) and at 8
// points `radius` metres around it; nullopt where there is no terrain.
std::optional<float> terrainHeightNear(const Registry& registry, float x, float z, float radius = 0.0f);

// `path` with its camera kept at least `clearance` metres above every
// terrain of the registry. Where the path already clears (sampled every
// `step` seconds, each sample against the ground within the distance to the
// next), it is returned unchanged. Otherwise it is rebuilt from those
// samples, each raised by a lift that is the required one max-filtered and
// then box-filtered over +-`smoothing` seconds (so it ramps in and out and
// is never less than required); orientations are the original ones.
// Samples before scene time `from` are left as they are. The scene-file
// member "clampAboveTerrain" and the built-in scenes use it.
CameraPathCurve clampPathAboveTerrain(const Registry& registry, const CameraPathCurve& path, float clearance,
                                      double from = -INFINITY, double step = 1.0 / 60.0, double smoothing = 0.5);
// Applies every CameraPath's clampAboveTerrain (createEngine calls it).
void clampCameraPathsAboveTerrain(Registry& registry);

// "camera under terrain 'mountains' at t = 15.53-17.47 s (up to 23.1 m below)", one per obstruction.
std::string describe(const PathObstruction& o);

}  // namespace nimbus
