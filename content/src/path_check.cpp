#include "nimbus/content/path_check.h"

#include <cmath>
#include <cstdio>

#include "nimbus/engine/check.h"
#include "nimbus/engine/components.h"
#include "nimbus/terrain/terrain.h"

namespace nimbus {

namespace {

std::string label(const Registry& r, Entity e, const char* kind) {
  const Name* n = r.tryGet<Name>(e);
  return std::string(kind) + " '" + (n ? n->value : "#" + std::to_string(e.index)) + "'";
}

// Collects one thing's inside/outside per sample into stretches.
struct Stretches {
  std::string what;
  bool terrain;
  std::vector<PathObstruction>* out;
  bool open = false;
  void sample(double t, bool inside, float depth) {
    if (!inside) {
      open = false;
      return;
    }
    if (!open) out->push_back(PathObstruction{what, terrain, t, t, 0, depth});
    open = true;
    PathObstruction& o = out->back();
    o.to = t;
    ++o.samples;
    o.deepest = std::max(o.deepest, depth);
  }
};

}  // namespace

std::vector<double> pathFrameTimes(const CameraPathCurve& path, double fps) {
  std::vector<double> times;
  const double t0 = path.startTime(), t1 = path.endTime();
  const double step = 1.0 / std::max(1e-3, fps);
  for (long i = 0;; ++i) {
    const double t = t0 + double(i) * step;
    if (t >= t1 - 1e-9) break;
    times.push_back(t);
  }
  times.push_back(t1);
  return times;
}

const CameraPathCurve* activeCameraPath(const Registry& registry, Entity* camera) {
  const Entity e = registry.view<Camera, Transform>().front();
  if (camera) *camera = e;
  if (!e.valid()) return nullptr;
  const CameraPath* p = registry.tryGet<CameraPath>(e);
  return p && p->curve ? p->curve.get() : nullptr;
}

std::vector<PathObstruction> findPathObstructions(const Registry& registry, const CameraPathCurve& path,
                                                  const std::vector<double>& times, float clearance, Entity camera) {
  std::vector<vec3> eye(times.size());
  for (size_t i = 0; i < times.size(); ++i) eye[i] = path.position(times[i]);
  std::vector<PathObstruction> out;
  registry.view<Terrain>().each([&](Entity e, const Terrain& t) {
    if (!t.field) return;
    const Transform* tr = registry.tryGet<Transform>(e);
    const vec3 centre = tr ? tr->position : vec3(0.0f);
    Stretches s{label(registry, e, "terrain"), true, &out};
    for (size_t i = 0; i < times.size(); ++i) {
      const std::optional<float> h = terrainSurfaceHeight(*t.field, centre, eye[i].x, eye[i].z);
      s.sample(times[i], h && eye[i].y < *h + clearance, h ? *h - eye[i].y : 0.0f);
    }
  });
  registry.view<Mesh>().each([&](Entity e, const Mesh& m) {
    if (!m.asset || e == camera) return;
    const Transform* tr = registry.tryGet<Transform>(e);
    const mat4 world = tr ? tr->matrix() : mat4(1.0f);
    Stretches s{label(registry, e, "mesh"), false, &out};
    for (size_t i = 0; i < times.size(); ++i)
      s.sample(times[i], meshContainsPoint(*m.asset, world, eye[i] - vec3(0.0f, clearance, 0.0f)), 0.0f);
  });
  return out;
}

std::optional<float> terrainHeightNear(const Registry& registry, float x, float z, float radius) {
  std::optional<float> best;
  registry.view<Terrain>().each([&](Entity e, const Terrain& t) {
    if (!t.field) return;
    const Transform* tr = registry.tryGet<Transform>(e);
    const vec3 centre = tr ? tr->position : vec3(0.0f);
    for (int k = 0; k < 9; ++k) {
      const float a = float(k) * (2.0f * kPi / 8.0f);
      const float r = k == 8 ? 0.0f : radius;
      const std::optional<float> h = terrainSurfaceHeight(*t.field, centre, x + r * std::cos(a), z + r * std::sin(a));
      if (h && (!best || *h > *best)) best = h;
    }
  });
  return best;
}

CameraPathCurve clampPathAboveTerrain(const Registry& registry, const CameraPathCurve& path, float clearance,
                                      double from, double step, double smoothing) {
  const double t0 = path.startTime(), t1 = path.endTime();
  const size_t n = std::max<size_t>(2, size_t(std::ceil((t1 - t0) / step)) + 1);
  std::vector<double> times(n);
  std::vector<vec3> positions(n);
  for (size_t i = 0; i < n; ++i) {
    times[i] = i + 1 == n ? t1 : t0 + double(i) * step;
    positions[i] = path.position(times[i]);
  }
  // The lift each sample needs, against the ground within reach of its neighbours.
  std::vector<float> need(n, 0.0f);
  bool any = false;
  for (size_t i = 0; i < n; ++i) {
    const float reach = glm::length(positions[std::min(i + 1, n - 1)] - positions[i]);
    const std::optional<float> h = terrainHeightNear(registry, positions[i].x, positions[i].z, reach);
    if (h && positions[i].y < *h + clearance && times[i] >= from) {
      need[i] = *h + clearance - positions[i].y;
      any = true;
    }
  }
  if (!any) return path;
  const long w = std::max(1L, long(std::lround(smoothing / step)));
  std::vector<float> widened(n, 0.0f), lift(n, 0.0f);
  for (long i = 0; i < long(n); ++i)
    for (long j = std::max(0L, i - w); j <= std::min(long(n) - 1, i + w); ++j) widened[size_t(i)] = std::max(widened[size_t(i)], need[size_t(j)]);
  // Each average covers only values >= need[i] (the max filter spread them
  // over +-w), so the smoothed lift never falls short.
  for (long i = 0; i < long(n); ++i) {
    double sum = 0.0;
    long count = 0;
    for (long j = std::max(0L, i - w); j <= std::min(long(n) - 1, i + w); ++j, ++count) sum += widened[size_t(j)];
    lift[size_t(i)] = std::max(need[size_t(i)], float(sum / double(count)));
  }
  std::vector<CameraKeyframe> keys(n);
  for (size_t i = 0; i < n; ++i)
    keys[i] = CameraKeyframe{times[i], positions[i] + vec3(0.0f, lift[i], 0.0f), path.rotation(times[i]), std::nullopt};
  Result<CameraPathCurve> clamped = CameraPathCurve::create(std::move(keys), "camera path clamped above the terrain");
  NIMBUS_CHECK_MSG(clamped.ok(), clamped.error().format());
  CameraPathCurve out = std::move(clamped).value();
  out.setClampAboveTerrain(path.clampAboveTerrain());
  return out;
}

void clampCameraPathsAboveTerrain(Registry& registry) {
  std::vector<std::pair<Entity, std::shared_ptr<const CameraPathCurve>>> changed;
  registry.view<CameraPath>().each([&](Entity e, const CameraPath& p) {
    if (!p.curve || !p.curve->clampAboveTerrain()) return;
    CameraPathCurve c = clampPathAboveTerrain(registry, *p.curve, *p.curve->clampAboveTerrain());
    changed.emplace_back(e, std::make_shared<const CameraPathCurve>(std::move(c)));
  });
  for (auto& [e, curve] : changed) registry.get<CameraPath>(e).curve = std::move(curve);
}

std::string describe(const PathObstruction& o) {
  const bool terrain = o.terrain;
  char text[256];
  if (o.from == o.to)
    std::snprintf(text, sizeof text, "camera %s %s at t = %.2f s", terrain ? "under" : "inside", o.what.c_str(), o.from);
  else
    std::snprintf(text, sizeof text, "camera %s %s at t = %.2f-%.2f s", terrain ? "under" : "inside", o.what.c_str(),
                  o.from, o.to);
  std::string s = text;
  if (terrain && o.deepest > 0.0f) {
    std::snprintf(text, sizeof text, " (up to %.1f m below its surface)", o.deepest);
    s += text;
  } else if (terrain) {
    std::snprintf(text, sizeof text, " (%.1f m or less above its surface)", -o.deepest);
    s += text;
  }
  return s;
}

}  // namespace nimbus
