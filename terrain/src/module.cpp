#include "nimbus/terrain/module.h"

namespace nimbus {

// The terrain subsystem has no components yet; its issue adds them here.
void registerTerrainComponents(SceneSchema& /*schema*/) {}
void registerTerrainSystems(Engine& /*engine*/) {}

}  // namespace nimbus
