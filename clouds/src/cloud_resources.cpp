#include "nimbus/clouds/cloud_resources.h"

#include <chrono>
#include <cstdio>
#include <string>

namespace nimbus {

namespace {

uint64_t entityKey(Entity e) { return (uint64_t(e.generation) << 32) | e.index; }

}  // namespace

ModuleReport CloudResources::report() const {
  return ModuleReport{"clouds", bytesHeld(),
                      std::to_string(entryCount()) + " cached item" + (entryCount() == 1 ? "" : "s") +
                          " (cloud states: lit field copy and C-LOD; 3D tables)"};
}

CloudResources::CloudState& CloudResources::cloudState(Entity entity, const std::shared_ptr<const CloudField>& field) {
  Key k;
  k.kind = Key::Kind::CloudState;
  k.entity = entityKey(entity);
  if (auto state = cache_.find<CloudState>(k, field)) return *state;
  // The lit copy (density and light) and the C-LOD's arrays, about 2 floats a point each.
  return *cache_.store(k, std::make_shared<CloudState>(), field, field->pointCount() * 4 * sizeof(float));
}

const CloudResources::CloudState* CloudResources::preparedCloud(Entity entity,
                                                                const std::shared_ptr<const CloudField>& field) const {
  Key k;
  k.kind = Key::Kind::CloudState;
  k.entity = entityKey(entity);
  const std::shared_ptr<const CloudState> state = cache_.peek<CloudState>(k, field);
  return state && state->lod ? state.get() : nullptr;
}

std::shared_ptr<const PreintegrationTable3D> CloudResources::table3D(const TransferFunction& tf,
                                                                     const PreintegrationParams& p, int lengths,
                                                                     double maxLength, Profiler& profiler) {
  Key k;
  k.kind = Key::Kind::Table3D;
  k.content = tf.hash();
  k.params = {double(p.resolution), p.valueMin, p.valueMax, double(int(p.method)), double(p.exactSubdivisions),
              double(lengths), maxLength};
  if (auto t = cache_.find<const PreintegrationTable3D>(k)) return t;
  const auto start = std::chrono::steady_clock::now();
  auto t = std::make_shared<const PreintegrationTable3D>(PreintegrationTable3D::build(tf, p, lengths, maxLength));
  cache_.store(k, t, nullptr, size_t(p.resolution) * size_t(p.resolution) * size_t(lengths) * sizeof(PreintegratedSample));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  char buf[48];
  std::snprintf(buf, sizeof buf, " (%.1f ms): first use", ms);
  profiler.built("pre-integration table " + std::to_string(p.resolution) + "x" + std::to_string(p.resolution) + "x" +
                 std::to_string(lengths) + " for '" + tf.name() + "'" + buf);
  return t;
}

}  // namespace nimbus
