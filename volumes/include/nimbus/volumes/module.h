// Plug-in point of the volumes subsystem: the volumeActor scene component,
// and the extractor that turns actors into VolumeMedium proxies (building
// derived data on first use through one shared VolumeResources).
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/volumes/cloud_field.h"
#include "nimbus/volumes/volume_grid.h"
#include "nimbus/volumes/volume_resources.h"

namespace nimbus {

// Opens the grid a scene names ("head.nii.gz", "phantom:sphere",
// "mricron:ch2.nii.gz", ...); relative paths against baseDir. The loaders
// live in content/, which passes this in, so volumes does not depend on it.
using VolumeSource =
    std::function<Result<std::shared_ptr<VolumeGrid>>(const std::string& spec, const std::filesystem::path& baseDir)>;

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
struct VolumesContent {
  VolumeSource volume;
  std::function<Result<std::shared_ptr<CloudField>>(const ProceduralCloudParams&)> proceduralCloud;
  std::function<Result<std::shared_ptr<CloudField>>(const std::filesystem::path&, const VdbImportParams&)> vdbCloud;
};

// volumeActor and cloud.
void registerVolumesComponents(SceneSchema& schema, VolumesContent content);

// Front-end choices that apply to every actor of the engine.
struct VolumeRenderOptions {
  bool reference = false;  // render every actor with the brute-force reference integrator
};

// The volumes subsystem as one module: its components (with the content's
// sources), the cloud-lighting system, the view preparers (cloud C-LOD,
// meshes and tables; the actors' derived data) and the extractors (clouds,
// volume actors), around the shared derived-data cache it reports.
class VolumesModule final : public EngineModule {
 public:
  explicit VolumesModule(VolumesContent content = {})
      : content_(std::move(content)), resources_(std::make_shared<VolumeResources>()) {}
  ModuleReport report() const override { return resources_->report(); }
  void registerComponents(SceneSchema& schema) const override { registerVolumesComponents(schema, content_); }
  void install(Engine& engine) override;
  const std::shared_ptr<VolumeResources>& resources() const { return resources_; }

 private:
  VolumesContent content_;
  std::shared_ptr<VolumeResources> resources_;
};

// Installs a new VolumesModule on the engine; returns its derived-data
// cache (for --stats and tests).
std::shared_ptr<VolumeResources> registerVolumesSystems(Engine& engine);

}  // namespace nimbus
