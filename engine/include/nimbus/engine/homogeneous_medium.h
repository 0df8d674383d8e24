// The homogeneous box medium: the first real medium behind the media
// interface, integrated analytically.
#pragma once

#include <memory>

#include "nimbus/engine/components.h"
#include "nimbus/engine/medium.h"

namespace nimbus {

class HomogeneousBoxMedium final : public Medium {
 public:
  // localToWorld maps the unit cube [-0.5, 0.5]^3 to the box; it must be invertible.
  HomogeneousBoxMedium(const mat4& localToWorld, const HomogeneousMedium& medium);

  std::string_view kind() const override { return HomogeneousMedium::kName; }
  Aabb bounds() const override { return worldBounds_; }
  void prepare(const CameraView& view, const float* surfaceDepth, const std::shared_ptr<const SunVisibility>& sun) override;
  void segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const override;
  ShadowIdentity shadowIdentity() const override;

 private:
  mat4 worldToLocal_;
  mat3 worldToLocalLinear_;
  Aabb worldBounds_;
  HomogeneousMedium medium_;
  vec3 cameraLocal_;        // cameraWorld_ in box space; prepare() sets both
  vec3 cameraWorld_{0.0f};
};

}  // namespace nimbus
