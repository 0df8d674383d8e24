// Plug-in point of the volumes subsystem: registers its scene-file components
// with the schema and its systems and extractors with the engine. Front ends
// call it once per engine, after constructing it and before loading scenes.
#pragma once

#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"

namespace nimbus {

// Scene-file components of the volumes subsystem (none yet: see docs/architecture.md).
void registerVolumesComponents(SceneSchema& schema);
// Systems and extractors of the volumes subsystem (none yet).
void registerVolumesSystems(Engine& engine);

}  // namespace nimbus
