// Derived data of volume actors, built on first use, shared between actors
// and frames, and dropped when no actor has used it for a frame: a scene
// without volume actors builds and holds nothing.
//
// Keys (typed, compared exactly): the grid by identity and version, the
// transfer function by content hash, settings as numbers; an edited grid
// (VolumeGrid::changed()) gets new gradients, bricks and masks and keeps its
// tables; one that says which voxels it wrote (changed(box)) has the older
// version's gradients, bricks and masks updated there instead (counters
// volumes/gradientVoxels, volumes/bricks, volumes/emptyBrickFlags: how many
// were computed). Every build is reported to the profiler with what it was
// and why.
#pragma once

#include <array>
#include <compare>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "nimbus/engine/derived_cache.h"
#include "nimbus/engine/ecs.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/profiler.h"
#include "nimbus/volumes/bricks.h"
#include "nimbus/volumes/compact_voxels.h"
#include "nimbus/volumes/gradients.h"
#include "nimbus/media/preintegration.h"
#include "nimbus/volumes/shear_warp.h"
#include "nimbus/volumes/visible_iso.h"

namespace nimbus {

class VolumeResources final : public EngineModule {
 public:
  ModuleReport report() const override;
  std::shared_ptr<const PreintegrationTable2D> table(const TransferFunction& tf, const PreintegrationParams& params,
                                                     double length, Profiler& profiler);
  // `packed`: central differences in 16-bit components (computeGradients).
  std::shared_ptr<const GradientVolume> gradients(const std::shared_ptr<const VolumeGrid>& grid,
                                                  GradientEstimator estimator, bool packed, Profiler& profiler);
  // The lossless narrow copy of a static grid's voxels (compact_voxels.h).
  std::shared_ptr<const CompactVoxels> compactVoxels(const std::shared_ptr<const VolumeGrid>& grid, Profiler& profiler);
  // Min/max bricks of `cells`^3 cells; `around`: with BrickGrid::maxAround.
  std::shared_ptr<const BrickGrid> bricks(const std::shared_ptr<const VolumeGrid>& grid, Profiler& profiler,
                                          int cells = 8, bool around = false);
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

  // Call once per frame before the view phase uses it: drops what the
  // previous frame did not use.
  void beginFrame() { cache_.beginFrame(); }
  size_t entryCount() const { return cache_.entryCount(); }
  size_t bytesHeld() const { return cache_.bytesHeld(); }
  // Bytes held per Key::Kind (tables, gradients, bricks, empty-brick
  // masks, shear-warp, visible iso, compact voxels), as --stats prints them.
  static constexpr size_t kKinds = 7;
  std::array<size_t, kKinds> bytesByKind() const;

 private:
  // What an entry is derived from, compared exactly.
  struct Key {
    enum class Kind : uint8_t { Table2D, Gradients, Bricks, EmptyBricks, ShearWarp, VisibleIso, CompactVoxels };
    Kind kind = Kind::Table2D;
    const void* object = nullptr;  // the grid (identity; its owner pointer guards reuse of the address)
    uint64_t version = 0;          // the grid's version
    uint64_t content = 0;          // transfer-function content hash
    uint64_t other = 0;            // the table an empty-brick mask was made with
    std::array<double, 7> params{};  // settings
    auto operator<=>(const Key&) const = default;
  };
  static Key gridKey(Key::Kind kind, const std::shared_ptr<const VolumeGrid>& grid);
  // The entry `k` had at the newest older version of `grid` still cached,
  // with the voxels written since; nullopt when either is not known.
  template <class T>
  struct Older {
    Key key;
    std::shared_ptr<const T> value;
    GridBox written;
  };
  template <class T>
  std::optional<Older<T>> olderVersion(const Key& k, const std::shared_ptr<const VolumeGrid>& grid) const;
  // The older version's value, to update for the new one: itself when
  // nothing but the cache holds it (no frame still reads it), else a copy.
  // Its entry leaves the cache either way.
  template <class T>
  std::shared_ptr<T> takeForUpdate(Older<T>&& older);
  DerivedCache<Key> cache_;
};

}  // namespace nimbus
