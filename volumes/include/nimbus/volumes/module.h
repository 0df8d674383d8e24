// Plug-in point of the volumes subsystem (volume actors): the volumeActor
// scene component, the view preparer that builds each actor's derived data
// on first use through one shared VolumeResources, and the extractor that
// turns actors into VolumeMedium (or preview) media.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/volumes/temporal_buffer.h"
#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_grid.h"
#include "nimbus/volumes/volume_resources.h"

namespace nimbus {

// Opens the grid a scene names ("head.nii.gz", "phantom:sphere",
// "mricron:ch2.nii.gz", ...); relative paths against baseDir. The loaders
// live in content/, which passes this in, so volumes does not depend on it.
using VolumeSource =
    std::function<Result<std::shared_ptr<VolumeGrid>>(const std::string& spec, const std::filesystem::path& baseDir)>;

// A time-varying actor's series (scene format "series"): a procedural
// series (paper 003's phantoms) or numbered files, each a volume file.
struct SeriesSpec {
  std::string procedural;  // "fireball", "movingball"
  int size = 64;           // procedural: voxels a side
  std::string files;       // a printf pattern with one integer ("scan_%03d.nii.gz"), relative to the scene
  std::string nifti;       // or a 4D NIfTI file: its volumes are the frames
  int first = 0;           // the pattern's first number
  int frames = 10;
  std::optional<float> emptyUpTo;  // values at or below are one empty class (files: default the first frame's minimum)
  // Out of core (series_store.h): the store's folder (empty: the user's
  // cache, named by the source), budget, span and block size. The store is
  // made once and reused while its source is the same.
  struct OutOfCore {
    std::string folder;
    double memoryBudgetMB = 256.0;
    int spanFrames = 10;
    double blockMB = 64.0;
  };
  std::optional<OutOfCore> outOfCore;
};
using SeriesSource = std::function<Result<std::shared_ptr<const VolumeSeries>>(const SeriesSpec& spec,
                                                                            const std::filesystem::path& baseDir)>;

struct VolumesContent {
  VolumeSource volume;
  SeriesSource series;
};

// The volumeActor component.
void registerVolumesComponents(SceneSchema& schema, VolumesContent content);
// The scene format's names of the render modes ("dvr", "mip", ...).
const std::vector<std::pair<std::string, VolumeRenderMode>>& volumeModeNames();

// Front-end choices that apply to every actor of the engine.
struct VolumeRenderOptions {
  bool reference = false;  // render every actor with the brute-force reference integrator
};

// The volumes subsystem as one module: its component (with the content's
// volume source), the view preparer (the actors' derived data) and the
// extractor, around the shared derived-data cache it reports.
class VolumesModule final : public EngineModule {
 public:
  explicit VolumesModule(VolumesContent content = {})
      : content_(std::move(content)),
        resources_(std::make_shared<VolumeResources>()),
        temporal_(std::make_shared<std::map<uint64_t, std::shared_ptr<TemporalBuffer>>>()) {}
  // The derived data by kind, then the actors' own voxels (an editable
  // actor's copy included) and their edit queues, the time-varying actors'
  // series and their T-Buffers (frames cast without them by the
  // low-coherence fallback).
  ModuleReport report() const override;
  void registerComponents(SceneSchema& schema) const override { registerVolumesComponents(schema, content_); }
  void install(Engine& engine) override;
  const std::shared_ptr<VolumeResources>& resources() const { return resources_; }

 private:
  VolumesContent content_;
  std::shared_ptr<VolumeResources> resources_;
  // Series actors' T-Buffers (temporal_buffer.h), kept from frame to frame
  // by entity; dropped when the entity has no series actor.
  std::shared_ptr<std::map<uint64_t, std::shared_ptr<TemporalBuffer>>> temporal_;
  const Registry* registry_ = nullptr;  // the engine's, once installed (the engine owns this module)
};

// Installs a new VolumesModule on the engine; returns its derived-data
// cache (for --stats and tests).
std::shared_ptr<VolumeResources> registerVolumesSystems(Engine& engine);

}  // namespace nimbus
