// A camera ready to generate rays for an image of a given size.
#pragma once

#include "nimbus/engine/math.h"

namespace nimbus {

// Per-frame constants for generating primary rays quickly; CameraView::ray
// uses it too, so both give the same bits.
struct RayBasis {
  vec3 origin{0.0f};
  mat3 rotation{1.0f};
  float xScale = 0.0f, xOffset = 0.0f;  // camera-space x = px * xScale + xOffset at z = -1
  float yScale = 0.0f, yOffset = 0.0f;

  vec3 direction(float px, float py) const {
    return glm::normalize(rotation * vec3(px * xScale + xOffset, py * yScale + yOffset, -1.0f));
  }
};

struct CameraView {
  vec3 position{0.0f};
  quat rotation{1.0f, 0.0f, 0.0f, 0.0f};  // camera to world; the camera looks down local -Z
  float verticalFovRadians = 0.87f;
  float nearPlane = 0.05f;  // along the view axis, metres
  float farPlane = 1.0e5f;  // along the view axis, metres
  int width = 1;
  int height = 1;
  // Where in each pixel its primary ray passes, in pixels from the pixel's
  // top-left corner: the centre, or one sample's offset when the renderer
  // anti-aliases (RenderSettings::samplesPerPixel).
  vec2 subpixel{0.5f, 0.5f};

  vec3 forward() const { return rotation * vec3(0.0f, 0.0f, -1.0f); }
  vec3 right() const { return rotation * vec3(1.0f, 0.0f, 0.0f); }
  vec3 up() const { return rotation * vec3(0.0f, 1.0f, 0.0f); }
  float aspect() const { return float(width) / float(height); }

  // Primary ray through image position (px, py) in pixels; (0,0) is the
  // top-left corner of the image, pixel centres are at +0.5 (pixel x's ray
  // passes through x + subpixel.x).
  Ray ray(float px, float py) const;
  RayBasis basis() const;
  // Distance along a unit ray from the camera at which it crosses the near
  // (or far) plane.
  float nearT(const vec3& dir) const { return nearT(dir, forward()); }
  float farT(const vec3& dir) const { return farT(dir, forward()); }
  // The same with forward() taken once by the caller (a per-pixel loop's
  // stores may alias the rotation, so the compiler rotates again each time).
  float nearT(const vec3& dir, const vec3& fwd) const { return nearPlane / glm::dot(dir, fwd); }
  float farT(const vec3& dir, const vec3& fwd) const { return farPlane / glm::dot(dir, fwd); }
};

}  // namespace nimbus
