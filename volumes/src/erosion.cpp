#include "nimbus/volumes/erosion.h"

#include "nimbus/volumes/volume_actor.h"

#include <algorithm>
#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

namespace nimbus {

GridBox erode(VolumeGrid& grid, const Burr& burr, float emptyValue) {
  const bool finite = std::isfinite(burr.centre.x) && std::isfinite(burr.centre.y) && std::isfinite(burr.centre.z) &&
                      std::isfinite(burr.radius) && std::isfinite(burr.falloff) && std::isfinite(burr.strength) &&
                      std::isfinite(emptyValue);
  if (!finite || !(burr.radius > 0.0f) || !(burr.strength > 0.0f)) return {};
  const float radius = burr.radius, falloff = std::clamp(burr.falloff, 0.0f, radius);
  const float strength = std::min(burr.strength, 1.0f), inner = radius - falloff;
  // The voxels within the radius: a box in index space, clipped to the grid.
  const vec3 c = grid.volumeToIndex(burr.centre), r = vec3(radius) / grid.spacing();
  const glm::ivec3 dims = grid.dims();
  const vec3 lo = glm::ceil(c - r), hi = glm::floor(c + r);
  if (glm::any(glm::greaterThan(lo, vec3(dims - 1))) || glm::any(glm::lessThan(hi, vec3(0.0f)))) return {};
  GridBox box{glm::max(glm::ivec3(lo), glm::ivec3(0)), glm::min(glm::ivec3(hi), dims - 1)};
  GridBox written;
  for (int z = box.lo.z; z <= box.hi.z; ++z)
    for (int y = box.lo.y; y <= box.hi.y; ++y)
      for (int x = box.lo.x; x <= box.hi.x; ++x) {
        const float d = glm::length((vec3(x, y, z) - c) * grid.spacing());
        if (d >= radius) continue;
        const float w = d <= inner ? 1.0f : 1.0f - glm::smoothstep(inner, radius, d);
        float& v = grid.at(x, y, z);
        // Between v and the empty value, whatever the rounding (so the
        // fixed range holds), and exactly the empty value at full weight.
        const float k = strength * w;
        const float nv = k >= 1.0f ? emptyValue
                                   : std::clamp(v + k * (emptyValue - v), std::min(v, emptyValue), std::max(v, emptyValue));
        if (nv == v) continue;
        v = nv;
        written = written.merged(GridBox{glm::ivec3(x, y, z), glm::ivec3(x, y, z)});
      }
  return written;
}

bool VolumeEdits::submit(const Burr& burr) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (queue_.size() >= kMaxPending) {
    ++refused_;
    return false;
  }
  queue_.push_back(burr);
  return true;
}

size_t VolumeEdits::pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size();
}

uint64_t VolumeEdits::refused() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return refused_;
}

size_t VolumeEdits::apply() {
  std::vector<Burr> burrs;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    burrs.swap(queue_);
  }
  if (burrs.empty()) return 0;
  GridBox written;
  {
    std::unique_lock<std::shared_mutex> lock(voxels_);
    for (const Burr& b : burrs) written = written.merged(erode(*grid_, b, empty_));
  }
  if (!written.empty()) grid_->changed(written);
  applied_ += burrs.size();
  return burrs.size();
}

float VolumeEdits::sample(const vec3& volumePosition) const {
  std::shared_lock<std::shared_mutex> lock(voxels_);
  return grid_->sample(grid_->volumeToIndex(volumePosition));
}

size_t ErosionPath::countUntil(double t) const {
  if (keys.empty() || !(rate > 0.0) || !std::isfinite(t) || t < keys.front().time) return 0;
  const double end = std::min(t, keys.back().time);
  return std::min(kMaxBurrs, size_t(std::floor((end - keys.front().time) * rate + 1e-9)) + 1);
}

Burr ErosionPath::burr(size_t k) const {
  const double t = keys.front().time + double(k) / rate;
  size_t i = 0;
  while (i + 2 < keys.size() && keys[i + 1].time < t) ++i;
  vec3 centre = keys[i].centre;
  if (i + 1 < keys.size() && keys[i + 1].time > keys[i].time) {
    const float f = float(std::clamp((t - keys[i].time) / (keys[i + 1].time - keys[i].time), 0.0, 1.0));
    centre = glm::mix(keys[i].centre, keys[i + 1].centre, f);
  }
  return Burr{centre, radius, falloff, strength};
}

size_t VolumeEdits::followPath(const ErosionPath& path, double t) {
  const size_t want = path.countUntil(t);
  if (!loaded_) loaded_ = std::make_shared<const VolumeGrid>(*grid_);
  if (want == pathDone_) return 0;
  std::unique_lock<std::shared_mutex> lock(voxels_);
  if (want < pathDone_) {  // back in time: from the loaded data again
    grid_->values() = loaded_->values();
    grid_->changed();
    pathDone_ = 0;
  }
  GridBox written;
  for (size_t k = pathDone_; k < want; ++k) written = written.merged(erode(*grid_, path.burr(k), empty_));
  lock.unlock();
  if (!written.empty()) grid_->changed(written);
  const size_t n = want - pathDone_;
  pathDone_ = want;
  applied_ += n;
  return n;
}

std::optional<vec3> firstHit(const VolumeActor& actor, const mat4& worldFromVolume, const Ray& worldRay,
                             float alphaThreshold) {
  if (!actor.grid || !actor.transferFunction) return std::nullopt;
  const VolumeGrid& g = *actor.grid;
  // The ray in index space: volume space = index * spacing - extent / 2.
  const mat4 indexFromWorld = glm::inverse(worldFromVolume * glm::translate(mat4(1.0f), -0.5f * g.extent()) *
                                           glm::scale(mat4(1.0f), g.spacing()));
  const vec3 o = vec3(indexFromWorld * vec4(worldRay.origin, 1.0f));
  const vec3 d = vec3(indexFromWorld * vec4(worldRay.direction, 0.0f));
  const float dl = glm::length(d);
  if (!(dl > 0.0f) || !std::isfinite(dl)) return std::nullopt;
  const vec3 dir = d / dl;
  float t0 = 0.0f, t1 = INFINITY;
  const vec3 hi = vec3(g.dims() - 1);
  for (int axis = 0; axis < 3; ++axis) {
    if (std::abs(dir[axis]) < 1e-12f) {
      if (o[axis] < 0.0f || o[axis] > hi[axis]) return std::nullopt;
      continue;
    }
    float a = (0.0f - o[axis]) / dir[axis], b = (hi[axis] - o[axis]) / dir[axis];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  if (!(t1 > t0)) return std::nullopt;
  const bool iso = !actor.isosurfaces.empty();
  const float isoValue = iso ? actor.isosurfaces.front().value : 0.0f;
  const TransferFunction& tf = *actor.transferFunction;
  auto inside = [&](float v) { return iso ? v >= isoValue : tf.alpha(v) >= alphaThreshold; };
  if (inside(g.sample(o + t0 * dir))) return g.indexToVolume(o + t0 * dir);  // the ray starts in the material
  // Half-voxel steps, counted (a far camera's t would not move by 0.5 in float).
  const int steps = int(std::min(2.0 * double(t1 - t0), 1.0e6));
  for (int i = 1; i <= steps; ++i) {
    const vec3 p = o + (t0 + 0.5f * float(i)) * dir;
    if (inside(g.sample(p))) return g.indexToVolume(p);
  }
  return std::nullopt;
}

void makeEditable(VolumeActor& actor, std::optional<float> emptyValue) {
  if (!actor.grid) return;
  auto own = std::make_shared<VolumeGrid>(*actor.grid);
  actor.valueRange = std::make_pair(own->minValue(), own->maxValue());
  actor.edits = std::make_shared<VolumeEdits>(own, emptyValue.value_or(own->minValue()));
  actor.grid = own;
  // No gradient volume for live data: shading computes its gradient on the fly.
  if (actor.shadingGradient == ShadingGradient::Precomputed) actor.shadingGradient = ShadingGradient::LiveOpacity;
}

}  // namespace nimbus
