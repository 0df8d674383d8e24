#include "nimbus/engine/homogeneous_medium.h"

#include "nimbus/engine/hash.h"

namespace nimbus {

HomogeneousBoxMedium::HomogeneousBoxMedium(const mat4& localToWorld, const HomogeneousMedium& medium)
    : worldToLocal_(glm::inverse(localToWorld)),
      worldToLocalLinear_(worldToLocal_),
      worldBounds_(transformAabb(localToWorld, Aabb{vec3(-0.5f), vec3(0.5f)})),
      medium_(medium),
      cameraLocal_(worldToLocal_ * vec4(0.0f, 0.0f, 0.0f, 1.0f)) {}

void HomogeneousBoxMedium::prepare(const CameraView& view, const float*, const std::shared_ptr<const SunVisibility>&) {
  cameraWorld_ = view.position;
  cameraLocal_ = vec3(worldToLocal_ * vec4(view.position, 1.0f));
}

void HomogeneousBoxMedium::segments(const PixelRay& pixel, float tMin, float tMax,
                                    std::vector<MediumSegment>& out) const {
  // An affine map keeps the ray parameter: intersect in the box's own space
  // with the (unnormalised) transformed direction, and t stays in metres.
  Ray local;
  // Primary rays all start at the camera: its box-space position is computed once per frame.
  local.origin = pixel.ray.origin == cameraWorld_ ? cameraLocal_ : vec3(worldToLocal_ * vec4(pixel.ray.origin, 1.0f));
  local.direction = worldToLocalLinear_ * pixel.ray.direction;
  float t0, t1;
  if (!intersectAabb(local, Aabb{vec3(-0.5f), vec3(0.5f)}, tMin, tMax, t0, t1)) return;
  if (t1 <= t0) return;
  out.push_back(homogeneousSegment(t0, t1, medium_.sigmaT, medium_.emission));
}

ShadowIdentity HomogeneousBoxMedium::shadowIdentity() const {
  // Everything is in the key; the owner only has to outlive the entry.
  static const std::shared_ptr<const void> boxes = std::make_shared<int>(0);
  return ShadowIdentity{boxes, Hasher().add(worldToLocal_).add(medium_.sigmaT).value | 1};
}

}  // namespace nimbus
