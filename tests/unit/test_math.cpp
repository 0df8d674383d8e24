#include <gtest/gtest.h>

#include "nimbus/engine/math.h"
#include "nimbus/engine/view.h"

namespace nimbus {
namespace {

TEST(Math, RayBoxSlabs) {
  const Aabb box{vec3(-1.0f), vec3(1.0f)};
  float t0, t1;
  ASSERT_TRUE(intersectAabb(Ray{vec3(0, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
  EXPECT_FLOAT_EQ(t0, 4.0f);
  EXPECT_FLOAT_EQ(t1, 6.0f);
  // Inside: starts at tMin.
  ASSERT_TRUE(intersectAabb(Ray{vec3(0.5f, 0, 0), vec3(1, 0, 0)}, box, 0.1f, 100.0f, t0, t1));
  EXPECT_FLOAT_EQ(t0, 0.1f);
  EXPECT_FLOAT_EQ(t1, 0.5f);
  // Miss, and behind.
  EXPECT_FALSE(intersectAabb(Ray{vec3(3, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
  EXPECT_FALSE(intersectAabb(Ray{vec3(0, 0, 5), vec3(0, 0, 1)}, box, 0.0f, 100.0f, t0, t1));
  // Axis-parallel ray exactly on a face plane (0 * inf would be NaN).
  EXPECT_TRUE(intersectAabb(Ray{vec3(1.0f, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
  EXPECT_FALSE(intersectAabb(Ray{vec3(1.0001f, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
}

TEST(Math, TransformedBoxBoundsTheCorners) {
  const Aabb b = transformAabb(glm::mat4_cast(glm::angleAxis(glm::radians(45.0f), vec3(0, 1, 0))),
                               Aabb{vec3(-1.0f), vec3(1.0f)});
  EXPECT_NEAR(b.max.x, std::sqrt(2.0f), 1e-5f);
  EXPECT_NEAR(b.max.y, 1.0f, 1e-6f);
}

TEST(CameraView, RaysThroughCornersAndCentre) {
  CameraView v;
  v.width = 200;
  v.height = 100;
  v.verticalFovRadians = glm::radians(60.0f);
  const Ray centre = v.ray(100.0f, 50.0f);
  EXPECT_NEAR(glm::length(centre.direction - vec3(0, 0, -1)), 0.0f, 1e-6f);
  const Ray top = v.ray(100.0f, 0.0f);
  EXPECT_NEAR(std::atan2(top.direction.y, -top.direction.z), glm::radians(30.0f), 1e-5f);
  const Ray left = v.ray(0.0f, 50.0f);
  EXPECT_NEAR(-left.direction.x / -left.direction.z, 2.0f * std::tan(glm::radians(30.0f)), 1e-5f);
  EXPECT_NEAR(v.nearT(top.direction), v.nearPlane / std::cos(glm::radians(30.0f)), 1e-6f);
}

}  // namespace
}  // namespace nimbus
