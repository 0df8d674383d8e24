#include "nimbus/content/engine_setup.h"

#include "nimbus/clouds/module.h"
#include "nimbus/content/builtin_scenes.h"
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
  engine->install(std::make_shared<TerrainResources>());
  engine->install(std::make_shared<CloudsModule>());
  engine->install(std::make_shared<VolumesModule>());
  return engine;
}

const SceneSchema& fullSceneSchema() {
  static const SceneSchema schema = [] {
    SceneSchema s;
    registerEngineComponents(s);
    TerrainResources(TerrainContent{makeProceduralTerrain, loadHeightField}).registerComponents(s);
    CloudsModule(CloudsContent{makeCumulusField, importVdbCloud}).registerComponents(s);
    VolumesModule(VolumesContent{openVolumeSource, openSeriesSource}).registerComponents(s);
    // "base": "builtin:<name>" (scene_file.h): a built-in scene with edits.
    s.setBaseResolver([](const std::string& base) -> Result<Registry> {
      if (base.rfind("builtin:", 0) != 0) return Error("", "", "expected \"builtin:<name>\", got '" + base + "'");
      return makeBuiltinScene(base.substr(8));
    });
    return s;
  }();
  return schema;
}

}  // namespace nimbus
