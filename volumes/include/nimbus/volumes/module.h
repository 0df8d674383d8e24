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
#include "nimbus/volumes/volume_grid.h"
#include "nimbus/volumes/volume_resources.h"

namespace nimbus {

// Opens the grid a scene names ("head.nii.gz", "phantom:sphere",
// "mricron:ch2.nii.gz", ...); relative paths against baseDir. The loaders
// live in content/, which passes this in, so volumes does not depend on it.
using VolumeSource =
    std::function<Result<std::shared_ptr<VolumeGrid>>(const std::string& spec, const std::filesystem::path& baseDir)>;

void registerVolumesComponents(SceneSchema& schema, VolumeSource source);

// Front-end choices that apply to every actor of the engine.
struct VolumeRenderOptions {
  bool reference = false;  // render every actor with the brute-force reference integrator
};

// Adds the extractor; returns the shared derived-data cache (for --stats and tests).
std::shared_ptr<VolumeResources> registerVolumesSystems(Engine& engine);

}  // namespace nimbus
