// Built-in scenes, generated in code: the default scene of `nimbus render`
// and the named scenes shared by tests, benchmarks and examples.
#pragma once

#include <string>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/result.h"

namespace nimbus {

struct BuiltinSceneInfo {
  std::string name;
  std::string description;
};

std::vector<BuiltinSceneInfo> builtinScenes();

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

}  // namespace nimbus
