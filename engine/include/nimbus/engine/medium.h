// The media interface: how every volumetric thing (homogeneous boxes, ground
// fog, clouds, volume actors) contributes to a pixel.
//
// Model. Along a pixel's ray each medium is an emission-absorption medium
// with extinction sigma_i(t) (per metre) and emitted radiance q_i(t) (per
// metre). Where media overlap, the physical rule applies: extinctions add and
// emissions add, sigma = sum sigma_i, q = sum q_i. The compositor integrates
//     L = int_{tNear}^{tSurface} q(t) T(t) dt + T(tSurface) L_surface,
//     T(t) = exp(-int_{tNear}^{t} sigma),
// where tNear is the near plane and tSurface the depth of the opaque surface
// (infinity for the sky). Media behind the surface contribute nothing, a
// medium in front of another attenuates it, and a camera inside a medium
// integrates from the near plane.
//
// Segments. A medium describes its contribution along a ray as a list of
// segments sorted by t and not overlapping each other. A segment carries its
// pre-integrated values (the "associated colour" and optical depth of the
// pre-integration paper): its optical depth tau = int sigma, and the radiance
// C = int q(t) exp(-int_{t0}^{t} sigma) dt it sends towards its front end,
// self-attenuation included. Where a segment does not overlap a segment of
// another medium it is composited exactly as given. Where segments of
// different media overlap, the compositor splits them at every boundary and
// treats each one as homogeneous over its length (sigma = tau / length, q
// recovered from C); that is exact for homogeneous media and an error of
// second order in the segment length otherwise. A zero-length segment with
// tau > 0 is a surface-like layer (an isosurface): it is composited at its t.
//
// Lifetime and threads. Extractors create one Medium per frame (a proxy
// holding a snapshot of the component data). The renderer traces the
// opaque surfaces of the whole frame first, then calls prepare() once per
// medium on the main thread (it may run its own parallel loops), then
// segments() concurrently from worker threads: segments() must be const
// and thread-safe. With anti-aliasing (RenderSettings::samplesPerPixel) the
// frame is rendered once per sample, each with its view.subpixel, and
// prepare() is called again for each: it replaces what the last one made.
#pragma once

#include <cstdint>
#include <memory>
#include <string_view>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/profiler.h"
#include "nimbus/engine/sun_visibility.h"
#include "nimbus/engine/view.h"

namespace nimbus {

struct MediumSegment {
  float tNear = 0.0f;        // metres along the ray
  float tFar = 0.0f;         // >= tNear
  float opticalDepth = 0.0f; // tau >= 0 over [tNear, tFar]
  vec3 radiance{0.0f};       // C: light leaving the segment's front end, self-attenuated
};

struct PixelRay {
  Ray ray;
  // Pixel coordinates of a primary ray; -1 for any other ray (a shadow ray
  // towards the sun, a ray of a sun-space map): media that answer primary
  // rays from per-pixel data prepared for the view (projected tetrahedra)
  // must answer these from their geometry.
  int x = 0;
  int y = 0;
  bool primary() const { return x >= 0 && y >= 0; }
  // True when the medium may merge its segments into fewer (exactly, by
  // compositing them front to back), because nothing will be interleaved
  // with them. The renderer asks every medium with alone = true first; where
  // the depth ranges of two media's answers overlap along the ray (from the
  // first segment's tNear to the last one's tFar), it asks each of them
  // again with alone = false and composites those segments. So a merged
  // answer must span the medium's whole depth range along the ray, and an
  // unmerged one must resolve the medium's own variation (projected media
  // cross their tetrahedra exactly then). The `media/overlapRays` counter
  // says how many (pixel, medium) pairs were asked again.
  bool alone = false;
};

// What a medium's sun shadows depend on, when that stays the same from
// frame to frame (its data, placement and settings, never the view):
// `owner` is the asset they derive from (an entry dies with it), `key` a
// digest of the rest. key 0: they change every frame.
struct ShadowIdentity {
  std::shared_ptr<const void> owner;
  uint64_t key = 0;
};

class Medium {
 public:
  virtual ~Medium() = default;

  // Profiler and `nimbus info` name, e.g. "homogeneousMedium".
  virtual std::string_view kind() const = 0;

  // World-space bounds; media whose bounds miss the frustum may be skipped.
  virtual Aabb bounds() const = 0;

  // Per-frame work that needs the whole view, after the opaque surfaces are
  // known: `surfaceDepth` holds, per pixel (row-major, view.width x
  // view.height), the distance along the pixel's ray to the opaque surface
  // (+inf for sky). Rasterising media (projected tetrahedra) do their work
  // here and clip against it. `sun` (null when the frame has no sun, light
  // shafts are off or the medium does not receive sunlight) says how much
  // sunlight reaches points inside the medium past surfaces and other media
  // (sun_visibility.h); a medium may keep it for segments() of this frame.
  virtual void prepare(const CameraView& /*view*/, const float* /*surfaceDepth*/,
                       const std::shared_ptr<const SunVisibility>& /*sun*/) {}
  // Whether the medium's light depends on the sunlight reaching its inside
  // (lit media: fog, clouds), so that prepare() wants a SunVisibility.
  virtual bool receivesSunLight() const { return false; }

  // Counters of this frame's work (main thread, after the frame's media
  // have answered every pixel), e.g. the tetrahedra a projecting medium
  // drew, the samples a ray caster took.
  virtual void report(Profiler& /*profiler*/) const {}

  // Appends this medium's segments along `ray` within [tMin, tMax], sorted by
  // t, non-overlapping, each with tNear >= tMin and tFar <= tMax.
  virtual void segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const = 0;

  // Optical depth along any ray over [tMin, tMax]: what the medium takes
  // from sunlight on its way to a surface (media_shadows.h). Called from
  // worker threads, before prepare(): it must not need prepare()'s per-pixel
  // data. The default sums segments() for a non-primary ray (x = y = -1).
  virtual float opticalDepth(const Ray& ray, float tMin, float tMax) const;

  // Whether the medium takes part in sun shadows (the previews, whose
  // answers only exist for the camera's pixels, do not).
  virtual bool castsShadows() const { return true; }
  // Lets the renderer keep this medium's sun-space shadow map between
  // frames (media_shadows.h); the default rebuilds it every frame.
  virtual ShadowIdentity shadowIdentity() const { return {}; }

  // The index of the entity the extractor made this medium for (picking in
  // the editor); kNoEntity when none was set.
  static constexpr uint32_t kNoEntity = 0xffffffffu;
  uint32_t entity() const { return entity_; }
  void setEntity(uint32_t index) { entity_ = index; }

 private:
  uint32_t entity_ = kNoEntity;
};

// Pre-integrated values of a homogeneous stretch: optical depth sigma*length
// and radiance emission*length*(1 - exp(-tau))/tau, evaluated stably for tau
// near 0 and for huge tau.
MediumSegment homogeneousSegment(float tNear, float tFar, float sigmaT, const vec3& emission);

// (1 - exp(-x)) / x, continuous at x = 0, for x >= 0.
double oneMinusExpOverX(double x);

}  // namespace nimbus
