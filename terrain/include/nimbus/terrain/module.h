// Plug-in point of the terrain subsystem: registers its scene-file components
// with the schema and its systems and extractors with the engine. Front ends
// call it once per engine, after constructing it and before loading scenes.
#pragma once

#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"

namespace nimbus {

// Scene-file components of the terrain subsystem (none yet: see docs/architecture.md).
void registerTerrainComponents(SceneSchema& schema);
// Systems and extractors of the terrain subsystem (none yet).
void registerTerrainSystems(Engine& engine);

}  // namespace nimbus
