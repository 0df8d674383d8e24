// Sun shadows cast by media onto surfaces. A surface point that sees the sun
// past every mesh receives sun irradiance times exp(-tau), tau the summed
// optical depth of the media along the ray from the point towards the sun
// (Beer-Lambert; scattering into the shadow is not modelled). Knob
// `RenderSettings::mediaShadows`:
// - Off: media cast no shadows (the renderer asks them nothing);
// - Coarse: a sun-space optical-depth map per medium, built once a frame
//   (as game engines keep for cloud shadows): N x N texels over the
//   medium's bounds seen from the sun, each holding the optical depth
//   towards the sun at K + 1 depths spread over that texel's own stretch of
//   medium along the sun (segments taken as uniform inside), so a thin
//   layer keeps its depth resolution; looked up bilinearly across texels
//   and linearly in depth. Points under the medium read its whole depth,
//   points inside it part, points beside or above it nothing;
// - Exact: every shadow ray asks each medium whose bounds it meets for its
//   opticalDepth() (medium.h).
// Error against Exact and the cost of each are in docs/accuracy.md.
#pragma once

#include <cstddef>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/medium.h"

namespace nimbus {

enum class MediaShadows { Off, Coarse, Exact };

// The sun-space frame the maps use: w towards the sun, u and v across it.
void sunSpaceBasis(const vec3& towardsSun, vec3& u, vec3& v, vec3& w);
// The box's extent in that frame: lo and hi of (u, v, w) over its corners.
void sunSpaceBounds(const Aabb& box, const vec3& u, const vec3& v, const vec3& w, vec3& lo, vec3& hi);

class SunShadowMap {
 public:
  SunShadowMap() = default;
  // Casts resolution^2 rays towards the sun (unit `towardsSun`) through the
  // medium's bounds, rows in parallel (deterministic: texels are independent).
  static SunShadowMap build(const Medium& medium, const vec3& towardsSun, int resolution, int slices);

  // Optical depth between p and the sun through this medium (0 off the map).
  float opticalDepth(const vec3& p) const;
  // opticalDepth of 8 points (x[i], y[i], z[i]) at once, with its bits
  // lane by lane (AVX2; the texels and slices gathered). Every lane is
  // computed: the caller passes points it may ignore.
  void opticalDepth8(const float x[8], const float y[8], const float z[8], float out[8]) const;
  size_t bytes() const { return tau_.capacity() * sizeof(float) + range_.capacity() * sizeof(vec2); }
  bool empty() const { return n_ == 0; }

 private:
  vec3 u_{1, 0, 0}, v_{0, 0, 1}, w_{0, 1, 0};  // w: towards the sun
  float u0_ = 0, v0_ = 0, w0_ = 0;              // the map's corner in (u, v, w)
  float du_ = 1, dv_ = 1, dw_ = 1;              // texel sizes and slice spacing
  int n_ = 0, k_ = 0;                           // texels per side, slices
  std::vector<float> tau_;                      // (j n + i) (k + 1) + slice
  std::vector<vec2> range_;                     // per texel: the w of its first and last segment
};

}  // namespace nimbus
