// Built-in scenes, generated in code: the default scene of `nimbus render`
// and the named scenes shared by tests, benchmarks and examples.
#pragma once

#include <string>
#include <vector>

#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/ecs.h"
#include "nimbus/engine/result.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {

struct BuiltinSceneInfo {
  std::string name;
  std::string description;
};

std::vector<BuiltinSceneInfo> builtinScenes();

// Built-in camera paths (`--path builtin:<name>`): parts of a built-in
// scene's own path, for regression runs and the README's examples.
struct BuiltinPathInfo {
  std::string name;
  std::string scene;  // the built-in scene it belongs to ("default", "terrain", ...)
  std::string description;
  double from = 0.0, to = 1.0;  // the part of the scene's path, as fractions of its duration
  std::vector<std::string> alsoIn = {};  // other built-in scenes with the same camera path
  bool belongsTo(const std::string& sceneName) const;
};
std::vector<BuiltinPathInfo> builtinPaths();
// The path called `name` cut out of `scenePath` (the scene's own path); an
// error lists the names.
Result<CameraPathCurve> makeBuiltinPath(const std::string& name, const CameraPathCurve& scenePath);
const BuiltinPathInfo* findBuiltinPath(const std::string& name);

// The scene called `name` (see builtinScenes()); an error lists the names.
Result<Registry> makeBuiltinScene(const std::string& name);

// The default scene: rolling ground, a textured glTF box (Cesium's, compiled
// in), spheres and columns, the sun and an analytic sky, a fog box in the
// valley, the MRI head as a volume actor (a phantom without mricron-data),
// cumulus clouds above the valley (a 129x17x129 C-LOD cloud), 2049^2 C-LOD
// mountains around the level with ground fog in their valleys, and a
// 30-second camera path that orbits and descends into the fog box, then
// climbs through the clouds, crosses the mountains and descends into the
// valley fog.
Registry makeDefaultScene();

// The MRI head (Colin27 from Debian's mricron-data, or the Shepp-Logan
// phantom without it) as a shaded volume actor, with an 8 s orbit.
Registry makeVolumeHeadScene();
// The same head cut in half along the mid-sagittal plane, with the
// mri-anatomy preset, so skin, skull and brain read on the cut face; its
// camera swings over the cut.
Registry makeVolumeHeadScene(bool cutaway);
// Paper 002: the temporal-bone phantom and the MRI head, live-edited by
// scripted erosion paths (8 s), shaded on the fly.
Registry makeLiveEditScene();
// The peer's workload (issue 18): Colin27 as VTK's CPU ray caster renders
// it in scripts/vtk-peer.py (builtin:vtk-composite, -shaded, -mip), with
// VTK's early ray termination.
Registry makeVtkPeerScene(VolumeRenderMode mode, bool shaded);
// Where VTK's vtkFixedPointVolumeRayCastMapper stops a ray: its remaining
// opacity is 15-bit fixed point (0x7fff for 1) and the ray ends once it is
// below 0xff (vtkFixedPointVolumeRayCastHelper.h).
inline constexpr float kVtkTerminationTransmittance = 255.0f / 32767.0f;

}  // namespace nimbus
