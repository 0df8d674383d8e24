#include "nimbus/engine/math.h"

namespace nimbus {

bool intersectAabb(const Ray& ray, const Aabb& box, float tMin, float tMax, float& tEnter, float& tExit) {
  float t0 = tMin, t1 = tMax;
  for (int axis = 0; axis < 3; ++axis) {
    const float inv = 1.0f / ray.direction[axis];
    float tA = (box.min[axis] - ray.origin[axis]) * inv;
    float tB = (box.max[axis] - ray.origin[axis]) * inv;
    if (std::isnan(tA) || std::isnan(tB)) {
      // Direction component is zero and the origin lies on a slab plane:
      // inside when the origin is within the slab.
      if (ray.origin[axis] < box.min[axis] || ray.origin[axis] > box.max[axis]) return false;
      continue;
    }
    if (tA > tB) std::swap(tA, tB);
    t0 = tA > t0 ? tA : t0;
    t1 = tB < t1 ? tB : t1;
    if (t0 > t1) return false;
  }
  tEnter = t0;
  tExit = t1;
  return true;
}

Aabb transformAabb(const mat4& m, const Aabb& box) {
  Aabb out;
  if (box.empty()) return out;
  for (int i = 0; i < 8; ++i) {
    const vec3 corner((i & 1) ? box.max.x : box.min.x, (i & 2) ? box.max.y : box.min.y,
                      (i & 4) ? box.max.z : box.min.z);
    out.extend(vec3(m * vec4(corner, 1.0f)));
  }
  return out;
}

}  // namespace nimbus
