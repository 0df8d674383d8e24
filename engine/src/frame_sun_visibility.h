// The renderer's SunVisibility (sun_visibility.h) for one frame: opaque surfaces from
// the frame's Embree scene (a sun-space depth map, or occlusion rays) and
// the other shadow-casting media (their sun-space optical-depth maps, or
// their opticalDepth()). Private to the engine: Embree types stay in src/.
#pragma once

#include <embree3/rtcore.h>

#include <memory>
#include <vector>

#include "nimbus/engine/media_shadows.h"
#include "nimbus/engine/sun_visibility.h"

namespace nimbus {

class EmbreeSurfaces;

// The first opaque surface seen from the sun, per texel of an orthographic
// sun-space grid over a region: its depth w (towards the sun) and its
// plane's slopes dw/du, dw/dv (from the hit's geometric normal), so that a
// point is compared with the surface's plane extended to the point's own
// (u, v): sloping ground does not shadow itself, and no constant bias
// lets light leak into the shadow right behind a caster.
class SurfaceShadowMap {
 public:
  // resolution^2 rays along -towardsSun from above the scene's bounds,
  // rows in parallel (each texel independent: deterministic).
  static SurfaceShadowMap build(const EmbreeSurfaces& surfaces, const vec3& towardsSun, const Aabb& region,
                                int resolution);
  // 1 where p sees the sun past every surface, 0 behind one, filtered over
  // the four nearest texels; 1 off the map.
  float visibility(const vec3& p) const;
  // visibility() at 8 points at once, the same operations lane by lane (so
  // the same bits).
  void visibility8(const float x[8], const float y[8], const float z[8], float out[8]) const;
  // The largest w (distance towards the sun) of a surface over the box's
  // footprint: no surface can shadow points of the box with larger w.
  float highestOver(const Aabb& box) const;
  size_t bytes() const { return texels_.capacity() * sizeof(Texel); }
  float texelSize() const { return n_ > 0 ? std::max(du_, dv_) : 0.0f; }

 private:
  struct Texel {
    float w = -INFINITY;  // of the first surface at the texel's centre; -inf where none
    float dwdu = 0.0f, dwdv = 0.0f;
  };
  vec3 u_{1, 0, 0}, v_{0, 0, 1}, w_{0, 1, 0};
  float u0_ = 0, v0_ = 0, du_ = 1, dv_ = 1, bias_ = 0;
  int n_ = 0;
  std::vector<Texel> texels_;
};

struct ShadowCaster {
  const Medium* medium = nullptr;
  std::shared_ptr<const SunShadowMap> map;  // Coarse only
};

class FrameSunVisibility final : public SunVisibility {
 public:
  // `scene` may be null (no surfaces); it is retained until destruction.
  FrameSunVisibility(const vec3& towardsSun, LightShafts mode, RTCScene scene, std::shared_ptr<const SurfaceShadowMap> map,
                std::vector<ShadowCaster> casters);
  ~FrameSunVisibility() override;
  FrameSunVisibility(const FrameSunVisibility&) = delete;
  FrameSunVisibility& operator=(const FrameSunVisibility&) = delete;

  vec3 towardsSun() const override { return sun_; }
  LightShafts mode() const override { return mode_; }
  float detail() const override { return mode_ != LightShafts::Exact && map_ ? map_->texelSize() : 0.0f; }
  float visibility(const vec3& p, const Medium* self) const override;
  // The surface map 8-wide; the other media lane by lane.
  void visibility8(const float x[8], const float y[8], const float z[8], unsigned lanes, const Medium* self,
                   float out[8]) const override;
  bool mayShadow(const Aabb& box, const Medium* self) const override;

 private:
  // The optical depth towards the sun through every shadow caster but `self`.
  double othersOpticalDepth(const vec3& p, const Medium* self) const;
  vec3 sun_;
  LightShafts mode_;
  RTCScene scene_ = nullptr;
  Aabb sceneBounds_;
  std::shared_ptr<const SurfaceShadowMap> map_;
  std::vector<ShadowCaster> casters_;
};

}  // namespace nimbus
