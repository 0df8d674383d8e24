// The frame description: a flat, read-only snapshot of what rendering needs,
// extracted from the registry once per frame (Filament's FScene::prepare).
// Renderers read only this; they never see the live registry.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/medium.h"
#include "nimbus/engine/mesh.h"
#include "nimbus/engine/sun_horizon.h"
#include "nimbus/engine/view.h"

namespace nimbus {

struct SunLight {
  bool present = false;
  vec3 directionToSun{0.0f, 1.0f, 0.0f};  // unit
  vec3 irradiance{0.0f};                   // on a surface facing the sun
  float angularRadius = 0.0046f;           // radians
};

// Evaluates the analytic sky of the Sky component; cheap to copy.
class SkyModel {
 public:
  SkyModel() = default;  // black sky
  SkyModel(const vec3& zenith, const vec3& horizon, const vec3& ground, float intensity, float sunGlow,
           const SunLight& sun);

  // Radiance arriving from direction `dir` (unit, world space), sun disk included.
  vec3 radiance(const vec3& dir) const;
  // Irradiance from the whole sky (sun disk excluded) on a surface with unit normal n, ignoring occlusion.
  vec3 irradiance(const vec3& n) const;
  // The two hemispheres irradiance() blends (for kernels that blend them 8 at a time, as it does).
  const vec3& upperIrradiance() const { return upperIrradiance_; }
  const vec3& lowerIrradiance() const { return lowerIrradiance_; }

 private:
  vec3 background(const vec3& dir) const;  // without the sun disk
  vec3 zenith_{0.0f}, horizon_{0.0f}, ground_{0.0f};
  float sunGlow_ = 0.0f;
  SunLight sun_;
  vec3 upperIrradiance_{0.0f};  // irradiance on an upward-facing surface (numerically integrated once)
  vec3 lowerIrradiance_{0.0f};  // on a downward-facing one
  vec3 sunDiskRadiance_{0.0f};
};

struct MeshDraw {
  std::shared_ptr<const MeshAsset> asset;
  mat4 transform{1.0f};  // asset space -> world
  uint32_t entity = 0;   // the entity's index, for messages
  // Set: the draw's shadows on itself and on the draws sharing this horizon
  // come from it, not from shadow rays (sun_horizon.h).
  std::shared_ptr<const SunHorizon> sunHorizon;
};

// The camera is inside something solid (under a terrain's surface): every
// primary ray starts in it, so the renderer shows the solid's albedo lit by
// the sky and sun as if facing up, at the near plane, with no surfaces or
// media, and counts the frame (`camera/insideSolid` in the timings).
struct InsideSolid {
  bool present = false;
  vec3 albedo{0.0f};
  std::string what;  // "terrain 'mountains'", for messages
};

struct FrameDescription {
  uint64_t frameIndex = 0;
  double time = 0.0;  // seconds
  bool hasCamera = false;
  CameraView camera;
  SunLight sun;
  SkyModel sky;
  std::vector<MeshDraw> meshes;
  InsideSolid insideSolid;
  // Per-frame medium proxies made by the extractors; the renderer calls
  // prepare() on each (main thread) before tracing.
  std::vector<std::unique_ptr<Medium>> media;
};

}  // namespace nimbus
