#include "nimbus/content/engine_setup.h"

#include "nimbus/content/clouds.h"
#include "nimbus/content/path_check.h"
#include "nimbus/content/terrain_sources.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/terrain/module.h"
#include "nimbus/volumes/module.h"

namespace nimbus {

std::unique_ptr<Engine> createEngine(Registry registry) {
  clampCameraPathsAboveTerrain(registry);
  auto engine = std::make_unique<Engine>(std::move(registry));
  registerTerrainSystems(*engine);
  registerVolumesSystems(*engine);
  return engine;
}

const SceneSchema& fullSceneSchema() {
  static const SceneSchema schema = [] {
    SceneSchema s;
    registerEngineComponents(s);
    registerTerrainComponents(s, TerrainContent{makeProceduralTerrain, loadHeightField});
    registerVolumesComponents(s, VolumesContent{openVolumeSource, makeCumulusField, importVdbCloud});
    return s;
  }();
  return schema;
}

}  // namespace nimbus
