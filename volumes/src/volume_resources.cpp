#include "nimbus/volumes/volume_resources.h"

#include "nimbus/engine/memory_budget.h"

#include <chrono>
#include <cstdio>
#include <sstream>

namespace nimbus {

namespace {

const char* estimatorName(GradientEstimator e) {
  switch (e) {
    case GradientEstimator::CentralDifferences: return "central differences";
    case GradientEstimator::Regression3: return "regression 3^3";
    case GradientEstimator::Regression5: return "regression 5^3";
  }
  return "?";
}

class BuildTimer {
 public:
  explicit BuildTimer(Profiler& p) : profiler_(p), start_(std::chrono::steady_clock::now()) {}
  void done(const std::string& what, const std::string& why = "first use") {
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
    char buf[32];
    std::snprintf(buf, sizeof buf, " (%.1f ms): ", ms);
    profiler_.built(what + buf + why);
  }

 private:
  Profiler& profiler_;
  std::chrono::steady_clock::time_point start_;
};

// "12x12x12" for a box.
std::string boxSize(const GridBox& b) {
  const glm::ivec3 n = b.empty() ? glm::ivec3(0) : b.hi - b.lo + 1;
  return std::to_string(n.x) + "x" + std::to_string(n.y) + "x" + std::to_string(n.z);
}

}  // namespace

std::array<size_t, VolumeResources::kKinds> VolumeResources::bytesByKind() const {
  static_assert(size_t(Key::Kind::CompactVoxels) + 1 == kKinds);
  std::array<size_t, kKinds> bytes{};
  cache_.forEachSize([&](const Key& k, size_t b) { bytes[size_t(k.kind)] += b; });
  return bytes;
}

ModuleReport VolumeResources::report() const {
  static const char* names[kKinds] = {"tables", "gradients", "bricks", "empty-brick masks", "shear-warp", "visible iso", "compact voxels"};
  const std::array<size_t, kKinds> bytes = bytesByKind();
  std::string kinds;
  for (size_t k = 0; k < kKinds; ++k) kinds += std::string(k ? ", " : "") + names[k] + " " + formatBytes(bytes[k]);
  return ModuleReport{"volumes", bytesHeld(),
                      std::to_string(entryCount()) + " cached item" + (entryCount() == 1 ? "" : "s") + " (" + kinds + ")"};
}

template <class T>
std::optional<VolumeResources::Older<T>> VolumeResources::olderVersion(const Key& k,
                                                                      const std::shared_ptr<const VolumeGrid>& grid) const {
  // Keys order by version after kind and object: the last match is the newest.
  auto [key, value] = cache_.findLast<T>(
      [&](const Key& other) {
        Key same = other;
        same.version = k.version;
        return same == k && other.version < k.version;
      },
      grid);
  if (!value) return std::nullopt;
  const std::optional<GridBox> written = grid->changedSince(key.version);
  if (!written) return std::nullopt;
  return Older<T>{key, std::move(value), *written};
}

template <class T>
std::shared_ptr<T> VolumeResources::takeForUpdate(Older<T>&& older) {
  cache_.erase(older.key);
  // Every value was made non-const (make_shared<T>) before the cache held it as const.
  if (older.value.use_count() == 1) return std::const_pointer_cast<T>(std::move(older.value));
  return std::make_shared<T>(*older.value);
}

VolumeResources::Key VolumeResources::gridKey(Key::Kind kind, const std::shared_ptr<const VolumeGrid>& grid) {
  Key k;
  k.kind = kind;
  k.object = grid.get();
  k.version = grid->version();
  return k;
}

std::shared_ptr<const PreintegrationTable2D> VolumeResources::table(const TransferFunction& tf,
                                                                    const PreintegrationParams& p, double length,
                                                                    Profiler& profiler) {
  Key k;
  k.kind = Key::Kind::Table2D;
  k.content = tf.hash();
  k.params = {double(p.resolution), p.valueMin, p.valueMax, double(int(p.method)), double(p.exactSubdivisions), length, 0.0};
  if (auto t = cache_.find<const PreintegrationTable2D>(k)) return t;
  BuildTimer timer(profiler);
  auto t = std::make_shared<const PreintegrationTable2D>(PreintegrationTable2D::build(tf, p, length));
  cache_.store(k, t, nullptr, size_t(p.resolution) * size_t(p.resolution) * sizeof(PreintegratedSample));
  timer.done(std::string("pre-integration table ") + std::to_string(p.resolution) + "x" +
             std::to_string(p.resolution) + (p.method == PreintegrationMethod::Exact ? " exact" : " fast") +
             " for transfer function '" + tf.name() + "'");
  return t;
}

std::shared_ptr<const GradientVolume> VolumeResources::gradients(const std::shared_ptr<const VolumeGrid>& grid,
                                                                 GradientEstimator e, bool packed, Profiler& profiler) {
  packed = packed && e == GradientEstimator::CentralDifferences;  // the regression's are floats either way
  Key k = gridKey(Key::Kind::Gradients, grid);
  k.params[0] = double(int(e));
  k.params[1] = packed ? 1.0 : 0.0;
  if (auto g = cache_.find<const GradientVolume>(k, grid)) return g;
  BuildTimer timer(profiler);
  const std::string what = std::string("gradients (") + estimatorName(e) + (packed ? ", 16-bit" : "") + ") of " + grid->source();
  if (auto older = olderVersion<GradientVolume>(k, grid)) {
    const GridBox written = older->written;
    const std::shared_ptr<GradientVolume> g = takeForUpdate(std::move(*older));
    const size_t voxels = updateGradients(*g, *grid, written);
    profiler.counter("volumes/gradientVoxels", double(voxels));
    cache_.store(k, std::shared_ptr<const GradientVolume>(g), grid, g->bytes());
    timer.done(what + " updated over " + std::to_string(voxels) + " voxels",
               "the grid changed in " + boxSize(written) + " voxels");
    return g;
  }
  auto g = std::shared_ptr<const GradientVolume>(computeGradients(*grid, e, packed));
  profiler.counter("volumes/gradientVoxels", double(grid->voxelCount()));
  cache_.store(k, g, grid, g->bytes());
  timer.done(what);
  return g;
}

std::shared_ptr<const CompactVoxels> VolumeResources::compactVoxels(const std::shared_ptr<const VolumeGrid>& grid,
                                                                   Profiler& profiler) {
  const Key k = gridKey(Key::Kind::CompactVoxels, grid);
  if (auto c = cache_.find<const CompactVoxels>(k, grid)) return c;
  BuildTimer timer(profiler);
  auto c = std::shared_ptr<const CompactVoxels>(makeCompactVoxels(*grid));
  cache_.store(k, c, grid, c->sizeBytes());
  timer.done(c->bytesPerVoxel ? std::to_string(8 * c->bytesPerVoxel) + "-bit copy of the voxels of " + grid->source()
                              : "no compact copy of the voxels of " + grid->source() + " (not integers spanning 2^16)");
  return c;
}

std::shared_ptr<const BrickGrid> VolumeResources::bricks(const std::shared_ptr<const VolumeGrid>& grid,
                                                         Profiler& profiler, int cells, bool around) {
  Key k = gridKey(Key::Kind::Bricks, grid);
  k.params[0] = double(cells);
  k.params[1] = around ? 1.0 : 0.0;
  if (auto b = cache_.find<const BrickGrid>(k, grid)) return b;
  BuildTimer timer(profiler);
  const std::string what = "min/max bricks (" + std::to_string(cells) + "^3 cells" + (around ? ", with their max around" : "") +
                           ") of " + grid->source();
  if (auto older = olderVersion<BrickGrid>(k, grid)) {
    const GridBox written = older->written;
    const std::shared_ptr<BrickGrid> b = takeForUpdate(std::move(*older));
    const GridBox changed = updateBricks(*b, *grid, written);
    profiler.counter("volumes/bricks", double(changed.count()));
    cache_.store(k, std::shared_ptr<const BrickGrid>(b), grid, b->bytes());
    timer.done(what + " updated in " + std::to_string(changed.count()) + " bricks",
               "the grid changed in " + boxSize(written) + " voxels");
    return b;
  }
  auto b = std::shared_ptr<const BrickGrid>(buildBricks(*grid, cells, around));
  profiler.counter("volumes/bricks", double(b->minValue.size()));
  cache_.store(k, b, grid, b->bytes());
  timer.done(what);
  return b;
}

std::shared_ptr<const std::vector<uint8_t>> VolumeResources::emptyBricks(
    const std::shared_ptr<const VolumeGrid>& grid, const TransferFunction& tf,
    const std::shared_ptr<const PreintegrationTable2D>& table, Profiler& profiler) {
  Key k = gridKey(Key::Kind::EmptyBricks, grid);
  k.content = tf.hash();
  k.other = uint64_t(reinterpret_cast<uintptr_t>(table.get()));  // the cached table's identity
  if (auto e = cache_.find<const std::vector<uint8_t>>(k, grid)) return e;
  auto b = bricks(grid, profiler);
  BuildTimer timer(profiler);
  const std::string what = "empty-brick flags of " + grid->source() + " for transfer function '" + tf.name() + "'";
  if (auto older = olderVersion<std::vector<uint8_t>>(k, grid)) {
    const GridBox written = older->written;
    const std::shared_ptr<std::vector<uint8_t>> e = takeForUpdate(std::move(*older));
    const GridBox changed = b->bricksHolding(written);
    updateEmptyBricks(*e, *b, changed, tf, table.get());
    profiler.counter("volumes/emptyBrickFlags", double(changed.count()));
    cache_.store(k, std::shared_ptr<const std::vector<uint8_t>>(e), grid, e->size());
    timer.done(what + " updated in " + std::to_string(changed.count()) + " bricks",
               "the grid changed in " + boxSize(written) + " voxels");
    return e;
  }
  auto e = std::make_shared<const std::vector<uint8_t>>(nimbus::emptyBricks(*b, tf, table.get()));
  profiler.counter("volumes/emptyBrickFlags", double(e->size()));
  cache_.store(k, e, grid, e->size());
  timer.done(what);
  return e;
}

std::shared_ptr<BinaryShearWarp> VolumeResources::shearWarp(const std::shared_ptr<const VolumeGrid>& grid,
                                                            const std::shared_ptr<const TransferFunction>& tf,
                                                            float unitDistance, Profiler& profiler) {
  Key k = gridKey(Key::Kind::ShearWarp, grid);
  k.content = tf->hash();
  k.params[0] = double(unitDistance);
  if (auto sw = cache_.find<BinaryShearWarp>(k, grid)) return sw;
  BuildTimer timer(profiler);
  auto sw = std::make_shared<BinaryShearWarp>(grid, tf, unitDistance);
  size_t bytes = 0;
  for (int a = 0; a < 3; ++a) bytes += size_t(sw->wordsPerColumn(a)) * grid->voxelCount() / size_t(grid->dims()[a]) * 8;
  cache_.store(k, sw, grid, bytes);
  timer.done("binary shear-warp masks of " + grid->source() + " for transfer function '" + tf->name() + "'");
  return sw;
}

std::shared_ptr<const VisibleIsoSurface> VolumeResources::visibleIso(const std::shared_ptr<const VolumeGrid>& grid,
                                                                     float threshold, GradientEstimator gradient,
                                                                     Profiler& profiler) {
  Key k = gridKey(Key::Kind::VisibleIso, grid);
  k.params[0] = double(threshold);
  k.params[1] = double(int(gradient));
  if (auto v = cache_.find<const VisibleIsoSurface>(k, grid)) return v;
  BuildTimer timer(profiler);
  auto v = std::make_shared<const VisibleIsoSurface>(grid, threshold, true, gradient);
  size_t bytes = 0;
  for (const ViewRegion& r : v->regions()) bytes += v->extractedCount(r) * 20;
  cache_.store(k, v, grid, bytes);
  timer.done("visibility-extracted isosurface voxels (24 regions) of " + grid->source());
  return v;
}


}  // namespace nimbus
