#include "nimbus/volumes/volume_resources.h"

#include <chrono>
#include <cstdio>
#include <sstream>

namespace nimbus {

namespace {

std::string gridKey(const std::shared_ptr<const VolumeGrid>& g) {
  std::ostringstream s;
  s << static_cast<const void*>(g.get());
  return s.str();
}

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
  void done(const std::string& what) {
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
    char buf[48];
    std::snprintf(buf, sizeof buf, " (%.1f ms): first use", ms);
    profiler_.built(what + buf);
  }

 private:
  Profiler& profiler_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

template <class T>
std::shared_ptr<const T> VolumeResources::find(const std::string& key, const std::shared_ptr<const void>& owner) {
  auto it = entries_.find(key);
  if (it == entries_.end()) return nullptr;
  if (owner && it->second.owner.lock() != owner) {  // the grid at this address is a new one
    entries_.erase(it);
    return nullptr;
  }
  it->second.lastUsed = frame_;
  return std::static_pointer_cast<const T>(it->second.data);
}

void VolumeResources::store(const std::string& key, std::shared_ptr<const void> data,
                            const std::shared_ptr<const void>& owner, size_t bytes) {
  entries_[key] = Entry{nullptr, std::move(data), owner, bytes, frame_};
}

void VolumeResources::beginFrame() {
  ++frame_;
  for (auto it = entries_.begin(); it != entries_.end();) {
    if (it->second.lastUsed + 1 < frame_)  // not used by the previous frame
      it = entries_.erase(it);
    else
      ++it;
  }
}

size_t VolumeResources::bytesHeld() const {
  size_t n = 0;
  for (const auto& [k, e] : entries_) n += e.bytes;
  return n;
}

std::shared_ptr<const PreintegrationTable2D> VolumeResources::table(const TransferFunction& tf,
                                                                    const PreintegrationParams& p, double length,
                                                                    Profiler& profiler) {
  std::ostringstream k;
  k << "table/" << tf.hash() << "/" << p.resolution << "/" << p.valueMin << "/" << p.valueMax << "/"
    << int(p.method) << "/" << p.exactSubdivisions << "/" << length;
  if (auto t = find<PreintegrationTable2D>(k.str(), nullptr)) return t;
  BuildTimer timer(profiler);
  auto t = std::make_shared<const PreintegrationTable2D>(PreintegrationTable2D::build(tf, p, length));
  store(k.str(), t, nullptr, size_t(p.resolution) * size_t(p.resolution) * sizeof(PreintegratedSample));
  timer.done(std::string("pre-integration table ") + std::to_string(p.resolution) + "x" +
             std::to_string(p.resolution) + (p.method == PreintegrationMethod::Exact ? " exact" : " fast") +
             " for transfer function '" + tf.name() + "'");
  return t;
}

VolumeResources::CloudState& VolumeResources::cloudState(const std::shared_ptr<const CloudField>& field) {
  std::ostringstream k;
  k << "cloud/" << static_cast<const void*>(field.get());
  auto it = entries_.find(k.str());
  if (it == entries_.end() || it->second.owner.lock() != field) {
    auto state = std::make_shared<CloudState>();
    entries_[k.str()] = Entry{state, state, field, field->pointCount() * 2, frame_};
    return *state;
  }
  it->second.lastUsed = frame_;
  return *std::static_pointer_cast<CloudState>(it->second.mutableData);
}

std::shared_ptr<const PreintegrationTable3D> VolumeResources::table3D(const TransferFunction& tf,
                                                                      const PreintegrationParams& p, int lengths,
                                                                      double maxLength, Profiler& profiler) {
  std::ostringstream k;
  k << "table3d/" << tf.hash() << "/" << p.resolution << "/" << p.valueMin << "/" << p.valueMax << "/" << int(p.method)
    << "/" << p.exactSubdivisions << "/" << lengths << "/" << maxLength;
  if (auto t = find<PreintegrationTable3D>(k.str(), nullptr)) return t;
  BuildTimer timer(profiler);
  auto t = std::make_shared<const PreintegrationTable3D>(PreintegrationTable3D::build(tf, p, lengths, maxLength));
  store(k.str(), t, nullptr, size_t(p.resolution) * size_t(p.resolution) * size_t(lengths) * sizeof(PreintegratedSample));
  timer.done("pre-integration table " + std::to_string(p.resolution) + "x" + std::to_string(p.resolution) + "x" +
             std::to_string(lengths) + " for '" + tf.name() + "'");
  return t;
}

std::shared_ptr<const GradientVolume> VolumeResources::gradients(const std::shared_ptr<const VolumeGrid>& grid,
                                                                 GradientEstimator e, Profiler& profiler) {
  const std::string k = "gradients/" + gridKey(grid) + "/" + std::to_string(int(e));
  if (auto g = find<GradientVolume>(k, grid)) return g;
  BuildTimer timer(profiler);
  auto g = std::shared_ptr<const GradientVolume>(computeGradients(*grid, e));
  store(k, g, grid, g->bytes());
  timer.done(std::string("gradients (") + estimatorName(e) + ") of " + grid->source());
  return g;
}

std::shared_ptr<const BrickGrid> VolumeResources::bricks(const std::shared_ptr<const VolumeGrid>& grid,
                                                         Profiler& profiler, int cells) {
  const std::string k = "bricks/" + gridKey(grid) + "/" + std::to_string(cells);
  if (auto b = find<BrickGrid>(k, grid)) return b;
  BuildTimer timer(profiler);
  auto b = std::shared_ptr<const BrickGrid>(buildBricks(*grid, cells));
  store(k, b, grid, b->bytes());
  timer.done("min/max bricks (" + std::to_string(cells) + "^3 cells) of " + grid->source());
  return b;
}

std::shared_ptr<const std::vector<uint8_t>> VolumeResources::emptyBricks(
    const std::shared_ptr<const VolumeGrid>& grid, const TransferFunction& tf,
    const std::shared_ptr<const PreintegrationTable2D>& table, Profiler& profiler) {
  std::ostringstream k;
  k << "empty/" << gridKey(grid) << "/" << tf.hash() << "/" << static_cast<const void*>(table.get());
  if (auto e = find<std::vector<uint8_t>>(k.str(), grid)) return e;
  auto b = bricks(grid, profiler);
  BuildTimer timer(profiler);
  auto e = std::make_shared<const std::vector<uint8_t>>(nimbus::emptyBricks(*b, tf, table.get()));
  store(k.str(), e, grid, e->size());
  timer.done("empty-brick flags of " + grid->source() + " for transfer function '" + tf.name() + "'");
  return e;
}

std::shared_ptr<BinaryShearWarp> VolumeResources::shearWarp(const std::shared_ptr<const VolumeGrid>& grid,
                                                            const std::shared_ptr<const TransferFunction>& tf,
                                                            float unitDistance, Profiler& profiler) {
  std::ostringstream k;
  k << "shearwarp/" << gridKey(grid) << "/" << tf->hash() << "/" << unitDistance;
  auto it = entries_.find(k.str());
  if (it != entries_.end() && it->second.owner.lock() == grid) {
    it->second.lastUsed = frame_;
    return std::static_pointer_cast<BinaryShearWarp>(it->second.mutableData);
  }
  BuildTimer timer(profiler);
  auto sw = std::make_shared<BinaryShearWarp>(grid, tf, unitDistance);
  size_t bytes = 0;
  for (int a = 0; a < 3; ++a) bytes += size_t(sw->wordsPerColumn(a)) * grid->voxelCount() / size_t(grid->dims()[a]) * 8;
  entries_[k.str()] = Entry{sw, sw, grid, bytes, frame_};
  timer.done("binary shear-warp masks of " + grid->source() + " for transfer function '" + tf->name() + "'");
  return sw;
}

std::shared_ptr<const VisibleIsoSurface> VolumeResources::visibleIso(const std::shared_ptr<const VolumeGrid>& grid,
                                                                     float threshold, GradientEstimator gradient,
                                                                     Profiler& profiler) {
  std::ostringstream k;
  k << "visibleiso/" << gridKey(grid) << "/" << threshold << "/" << int(gradient);
  if (auto v = find<VisibleIsoSurface>(k.str(), grid)) return v;
  BuildTimer timer(profiler);
  auto v = std::make_shared<const VisibleIsoSurface>(grid, threshold, true, gradient);
  size_t bytes = 0;
  for (const ViewRegion& r : v->regions()) bytes += v->extractedCount(r) * 20;
  store(k.str(), v, grid, bytes);
  timer.done("visibility-extracted isosurface voxels (24 regions) of " + grid->source());
  return v;
}


}  // namespace nimbus
