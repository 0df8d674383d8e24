// Small volume scenes for the volume renderer tests.
#pragma once

#include "nimbus/engine/components.h"
#include "nimbus/engine/engine.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/volume_actor.h"
#include "test_support.h"

namespace nimbus::test {

// Camera on +Z looking at a volume actor at the origin, scaled to about 1 m,
// with a sun and a constant sky; returns the engine with the volumes
// systems registered.
inline std::unique_ptr<Engine> volumeScene(VolumeActor actor, float distance = 2.2f, bool sun = true) {
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{vec3(0.3f, 0.4f, distance), lookAtRotation(vec3(0.3f, 0.4f, distance), vec3(0)), vec3(1)});
  r.emplace<Camera>(cam, Camera{40.0f, 0.01f, 100.0f});
  if (sun) r.emplace<Sun>(r.create(), Sun{glm::normalize(vec3(0.5f, 0.8f, 0.6f)), vec3(1.0f), 2.0f, 0.53f});
  test::addConstantSky(r, vec3(0.2f, 0.25f, 0.3f));
  const Entity v = r.create();
  const vec3 e = actor.grid->extent();
  const float size = std::max({e.x, e.y, e.z});
  r.emplace<Transform>(v, Transform{vec3(0), quat(1, 0, 0, 0), vec3(1.0f / size)});
  r.emplace<VolumeActor>(v, std::move(actor));
  auto engine = std::make_unique<Engine>(std::move(r));
  registerVolumesSystems(*engine);
  return engine;
}

inline double rmse(const FrameImage& a, const FrameImage& b) {
  double sum = 0.0;
  for (size_t i = 0; i < a.color.size(); ++i) {
    const vec3 d = a.color[i] - b.color[i];
    sum += double(glm::dot(d, d)) / 3.0;
  }
  return std::sqrt(sum / double(a.color.size()));
}

inline double maxAbs(const FrameImage& a, const FrameImage& b) {
  double m = 0.0;
  for (size_t i = 0; i < a.color.size(); ++i) {
    const vec3 d = glm::abs(a.color[i] - b.color[i]);
    m = std::max({m, double(d.x), double(d.y), double(d.z)});
  }
  return m;
}

// RMSE and largest per-pixel difference relative to the brightest pixel of the reference.
struct Diff {
  double rmse, max;
};
inline Diff relative(const FrameImage& a, const FrameImage& ref) {
  double peak = 0.0;
  for (const vec3& c : ref.color) peak = std::max({peak, double(c.x), double(c.y), double(c.z)});
  return Diff{rmse(a, ref) / peak, maxAbs(a, ref) / peak};
}

}  // namespace nimbus::test
