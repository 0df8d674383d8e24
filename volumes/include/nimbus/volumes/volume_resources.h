// Derived data of volume actors, built on first use, shared between actors
// and frames, and dropped when no actor has used it for a frame: a scene
// without volume actors builds and holds nothing.
//
// Keys: the grid (by identity) and the parameters of each kind of data; the
// transfer function by content hash. Every build is reported to the
// profiler with what it was and why ("first use").
#pragma once

#include <map>
#include <memory>
#include <string>

#include "nimbus/engine/profiler.h"
#include "nimbus/volumes/bricks.h"
#include "nimbus/volumes/cloud_lod.h"
#include "nimbus/volumes/cloud_medium.h"
#include "nimbus/volumes/gradients.h"
#include "nimbus/volumes/preintegration.h"
#include "nimbus/volumes/shear_warp.h"
#include "nimbus/volumes/visible_iso.h"

namespace nimbus {

class VolumeResources {
 public:
  std::shared_ptr<const PreintegrationTable2D> table(const TransferFunction& tf, const PreintegrationParams& params,
                                                     double length, Profiler& profiler);
  std::shared_ptr<const GradientVolume> gradients(const std::shared_ptr<const VolumeGrid>& grid,
                                                  GradientEstimator estimator, Profiler& profiler);
  std::shared_ptr<const BrickGrid> bricks(const std::shared_ptr<const VolumeGrid>& grid, Profiler& profiler,
                                          int cells = 8);
  std::shared_ptr<const std::vector<uint8_t>> emptyBricks(const std::shared_ptr<const VolumeGrid>& grid,
                                                           const TransferFunction& tf,
                                                           const std::shared_ptr<const PreintegrationTable2D>& table,
                                                           Profiler& profiler);
  // Mutable: it keeps its current shear for incremental updates (used from prepare(), main thread).
  std::shared_ptr<BinaryShearWarp> shearWarp(const std::shared_ptr<const VolumeGrid>& grid,
                                             const std::shared_ptr<const TransferFunction>& tf, float unitDistance,
                                             Profiler& profiler);
  std::shared_ptr<const VisibleIsoSurface> visibleIso(const std::shared_ptr<const VolumeGrid>& grid, float threshold,
                                                      GradientEstimator gradient, Profiler& profiler);

  // The C-LOD state of a cloud field (mutable: the update systems refine it
  // every frame and relight it when the sun moves).
  struct CloudState {
    std::unique_ptr<CloudLod> lod;
    std::shared_ptr<CloudProjectionStorage> projection = std::make_shared<CloudProjectionStorage>();
    vec3 litTowardsSun{0.0f};
    uint64_t litVersion = ~uint64_t(0);
    int litModel = -1;
    float litParams[3] = {0, 0, 0};
  };
  CloudState& cloudState(const std::shared_ptr<const CloudField>& field);
  std::shared_ptr<const PreintegrationTable3D> table3D(const TransferFunction& tf, const PreintegrationParams& params,
                                                       int lengths, double maxLength, Profiler& profiler);

  // Call once per frame before the extractors use it: drops what the
  // previous frame did not use.
  void beginFrame();
  size_t entryCount() const { return entries_.size(); }
  size_t bytesHeld() const;

 private:
  struct Entry {
    std::shared_ptr<void> mutableData;  // for the few resources that keep state (the shear-warp)
    std::shared_ptr<const void> data;
    std::weak_ptr<const void> owner;  // the grid it was derived from (expired: stale)
    size_t bytes = 0;
    uint64_t lastUsed = 0;
  };
  template <class T>
  std::shared_ptr<const T> find(const std::string& key, const std::shared_ptr<const void>& owner);
  void store(const std::string& key, std::shared_ptr<const void> data, const std::shared_ptr<const void>& owner,
             size_t bytes);

  std::map<std::string, Entry> entries_;
  uint64_t frame_ = 0;
};

}  // namespace nimbus
