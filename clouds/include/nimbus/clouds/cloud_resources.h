// State and derived data of cloud entities, built on first use and dropped
// when no cloud has used it for a frame: a scene without clouds builds and
// holds nothing.
//
// Keys (typed, compared exactly): a cloud's state by entity, guarded by its
// field (identity; a new field asset gets a new state); the 3D tables by the
// light ramp's content hash and settings as numbers. Every build is reported
// to the profiler with what it was and why.
#pragma once

#include <array>
#include <compare>
#include <memory>

#include "nimbus/clouds/cloud_field.h"
#include "nimbus/clouds/cloud_lod.h"
#include "nimbus/clouds/cloud_medium.h"
#include "nimbus/engine/derived_cache.h"
#include "nimbus/engine/ecs.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/profiler.h"
#include "nimbus/media/preintegration.h"

namespace nimbus {

class CloudResources {
 public:
  ModuleReport report() const;

  // The C-LOD state of one cloud entity (mutable: the update systems relight
  // it when the sun moves, the view phase refines it for the camera). The
  // lighting goes into the entity's own copy of its field, never into the
  // shared asset, so entities sharing a field (and the frame snapshots
  // pointing at it) are independent.
  struct CloudState {
    std::shared_ptr<CloudField> lit;  // the field's density with this entity's light
    uint64_t sourceVersion = ~uint64_t(0);  // of the asset the copy was made from
    std::unique_ptr<CloudLod> lod;
    // The view phase's: the frame's mesh and table (what the extractor reads).
    std::shared_ptr<const CloudMesh> mesh;
    std::shared_ptr<const PreintegrationTable3D> table;
    // Two, used by alternate frames: a frame still rendering keeps its own
    // while the next one is prepared and extracted.
    std::shared_ptr<CloudProjectionStorage> projection[2] = {std::make_shared<CloudProjectionStorage>(),
                                                             std::make_shared<CloudProjectionStorage>()};
    vec3 litTowardsSun{0.0f};
    uint64_t litVersion = ~uint64_t(0);
    int litModel = -1;
    float litParams[3] = {0, 0, 0};
  };
  CloudState& cloudState(Entity entity, const std::shared_ptr<const CloudField>& field);
  // The state the view phase prepared, or nullptr; changes nothing.
  const CloudState* preparedCloud(Entity entity, const std::shared_ptr<const CloudField>& field) const;
  std::shared_ptr<const PreintegrationTable3D> table3D(const TransferFunction& tf, const PreintegrationParams& params,
                                                       int lengths, double maxLength, Profiler& profiler);

  // Call once per frame before the view phase uses it: drops what the
  // previous frame did not use.
  void beginFrame() { cache_.beginFrame(); }
  size_t entryCount() const { return cache_.entryCount(); }
  size_t bytesHeld() const { return cache_.bytesHeld(); }

 private:
  // What an entry is derived from, compared exactly.
  struct Key {
    enum class Kind : uint8_t { Table3D, CloudState };
    Kind kind = Kind::Table3D;
    uint64_t entity = 0;             // the cloud entity (generation, index)
    uint64_t content = 0;            // light-ramp content hash
    std::array<double, 7> params{};  // settings
    auto operator<=>(const Key&) const = default;
  };
  DerivedCache<Key> cache_;
};

}  // namespace nimbus
