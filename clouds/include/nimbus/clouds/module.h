// Plug-in point of the clouds subsystem: the cloud scene component, the
// cloud-lighting system, the view preparer (C-LOD refinement, the frame's
// mesh and 3D table) and the extractor that turns each cloud into a
// CloudMedium, around one CloudResources per engine.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>

#include "nimbus/clouds/cloud_field.h"
#include "nimbus/clouds/cloud_resources.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"

namespace nimbus {

// A procedural cloud field (content's generator is passed in).
struct ProceduralCloudParams {
  glm::ivec3 dims{257, 33, 257};  // points per axis (y up), 2^L k + 1 each
  float cellSize = 20.0f;          // metres
  uint32_t seed = 1;
  float coverage = 0.45f;          // fraction of the sky with cloud, 0..1
};
struct VdbImportParams {
  float cellSize = 0.0f;   // metres per lattice cell; 0: the VDB's voxel size
  int maxCells = 256;      // the lattice's longest axis, in cells (the import resamples)
  std::string gridName;    // empty: the first float grid
};
// The cloud sources; the generator and the VDB importer live in content/,
// which passes them in, so clouds does not depend on it.
struct CloudsContent {
  std::function<Result<std::shared_ptr<CloudField>>(const ProceduralCloudParams&)> proceduralCloud;
  std::function<Result<std::shared_ptr<CloudField>>(const std::filesystem::path&, const VdbImportParams&)> vdbCloud;
};

// The cloud component.
void registerCloudsComponents(SceneSchema& schema, CloudsContent content);

class CloudsModule final : public EngineModule {
 public:
  explicit CloudsModule(CloudsContent content = {})
      : content_(std::move(content)), resources_(std::make_shared<CloudResources>()) {}
  ModuleReport report() const override { return resources_->report(); }
  void registerComponents(SceneSchema& schema) const override { registerCloudsComponents(schema, content_); }
  void install(Engine& engine) override;
  const std::shared_ptr<CloudResources>& resources() const { return resources_; }

 private:
  CloudsContent content_;
  std::shared_ptr<CloudResources> resources_;
};

// Installs a new CloudsModule on the engine; returns its cache (for tests
// and benchmarks).
std::shared_ptr<CloudResources> registerCloudsSystems(Engine& engine);

}  // namespace nimbus
