// Sunlight inside media: how much of the sun reaches a point of a medium
// past the opaque surfaces and the other media. It gives light shafts in
// valley fog below a ridge, a cloud's shadow on the fog under it, and a
// mountain's shadow on a low cloud. (media_shadows.h is the other way
// round: media shadowing surfaces.) The knob is `RenderSettings::lightShafts`:
// - Off: media are lit by the unshadowed sun, their own self-shadowing
//   aside (the clouds' single scattering);
// - Coarse: surfaces come from a sun-space depth map (N^2 texels over the
//   lit media's bounds; each texel keeps its surface's plane, and the four
//   nearest texels' tests are weighted bilinearly), the other media from
//   their sun-space optical-depth maps (media_shadows.h), asked at the
//   media's vertices and interpolated linearly in between (the fog asks
//   along the fragments of tetrahedra whose vertices disagree: where a
//   shadow's edge crosses);
// - Fine: the same maps, asked along every pixel's ray (below);
// - Exact: one Embree occlusion ray and each other medium's opticalDepth()
//   per query, asked as in Fine.
// The fog asks at its prisms' vertices (Coarse; plus along the edge
// tetrahedra's fragments), or along each stretch of
// a ray through one of its tetrahedra (a projected fragment, or an exact
// crossing) every half terrain sample or map texel, at most 4 times
// (Fine, Exact), and scales the sun's part of its light by the mean; its
// reference (exact render mode and Exact) asks every half terrain sample
// all along the ray. Clouds ask at their mesh's vertices (projected) or
// their cells' corners (ray and reference modes) in every mode, and scale
// the sun's part of the light g there.
// Error against Exact and the cost of each are in docs/accuracy.md.
#pragma once

#include "nimbus/engine/math.h"

namespace nimbus {

class Medium;

enum class LightShafts { Off, Coarse, Fine, Exact };

class SunVisibility {
 public:
  virtual ~SunVisibility() = default;
  // Unit vector towards the sun (world).
  virtual vec3 towardsSun() const = 0;
  // Coarse, Fine or Exact (above): where the medium should ask.
  virtual LightShafts mode() const = 0;
  bool exact() const { return mode() == LightShafts::Exact; }
  // The size of the smallest shadow detail the answers resolve (metres: the
  // coarse map's texel; 0 when exact): asking more often than this gains
  // nothing.
  virtual float detail() const = 0;
  // Fraction in [0, 1] of the sun's irradiance that reaches world point p:
  // 0 behind an opaque surface, times exp(-tau) through every
  // shadow-casting medium other than `self` (a medium's shadowing of
  // itself is its own lighting model). Thread-safe.
  virtual float visibility(const vec3& p, const Medium* self) const = 0;
  // visibility() at the points (x[k], y[k], z[k]) of the lanes k whose bit
  // is set in `lanes`, into out[k] (the other lanes are left alone), with
  // exactly the bits of one call per lane. The default makes those calls; an
  // implementation may answer several lanes at once.
  virtual void visibility8(const float x[8], const float y[8], const float z[8], unsigned lanes, const Medium* self,
                           float out[8]) const {
    for (unsigned m = lanes; m != 0; m &= m - 1) {
      const int k = __builtin_ctz(m);
      out[k] = visibility(vec3(x[k], y[k], z[k]), self);
    }
  }
  // False when nothing can come between any point of `box` and the sun
  // (then visibility() is 1 there): lets a medium skip its lookups.
  virtual bool mayShadow(const Aabb& box, const Medium* self) const = 0;
};

}  // namespace nimbus
