#include "nimbus/volumes/module.h"

namespace nimbus {

// The volumes subsystem has no components yet; its issue adds them here.
void registerVolumesComponents(SceneSchema& /*schema*/) {}
void registerVolumesSystems(Engine& /*engine*/) {}

}  // namespace nimbus
