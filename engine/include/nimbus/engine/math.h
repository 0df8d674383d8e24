// Math vocabulary of the engine: GLM types plus rays and boxes.
//
// Conventions (shared by every subsystem):
// - World space is right-handed, metres, +Y up (as glTF).
// - Cameras look down their local -Z with +Y up (as glTF).
// - A ray's direction is unit length, so t is a distance in metres.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace nimbus {

using vec2 = glm::vec2;
using vec3 = glm::vec3;
using vec4 = glm::vec4;
using dvec3 = glm::dvec3;
using ivec2 = glm::ivec2;
using mat3 = glm::mat3;
using mat4 = glm::mat4;
using quat = glm::quat;

constexpr float kInfinity = std::numeric_limits<float>::infinity();
constexpr float kPi = 3.14159265358979323846f;

struct Ray {
  vec3 origin{0.0f};
  vec3 direction{0.0f, 0.0f, -1.0f};  // unit length
};

// Axis-aligned box; empty when min > max on any axis.
struct Aabb {
  vec3 min{kInfinity};
  vec3 max{-kInfinity};

  bool empty() const { return min.x > max.x || min.y > max.y || min.z > max.z; }
  void extend(const vec3& p) {
    min = glm::min(min, p);
    max = glm::max(max, p);
  }
  void extend(const Aabb& b) {
    min = glm::min(min, b.min);
    max = glm::max(max, b.max);
  }
  vec3 center() const { return 0.5f * (min + max); }
  vec3 extent() const { return max - min; }
};

// Slab test. Returns the parametric interval [tEnter, tExit] of the ray inside
// the box, clipped to [tMin, tMax]; false when the interval is empty. Robust for
// axis-parallel rays (IEEE division by zero gives +-inf, and the NaN that
// 0 * inf would give is avoided by the min/max ordering).
bool intersectAabb(const Ray& ray, const Aabb& box, float tMin, float tMax, float& tEnter, float& tExit);

// Transform a box by an affine matrix (the result bounds the transformed box).
Aabb transformAabb(const mat4& m, const Aabb& box);

inline float luminance(const vec3& rgb) { return 0.2126f * rgb.r + 0.7152f * rgb.g + 0.0722f * rgb.b; }

// Limits on what input may give (files and options), so that a frame's
// arithmetic stays finite in float:
// the largest colour, emission or light intensity,
inline constexpr float kMaxRadiometric = 1e9f;
// the farthest a position may lie from the origin on any axis, in metres,
// and the largest scale (Embree refuses rays that are not finite).
inline constexpr float kMaxCoordinate = 1e9f;

}  // namespace nimbus
