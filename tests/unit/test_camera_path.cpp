#include <gtest/gtest.h>

#include "nimbus/engine/camera_path.h"

namespace nimbus {
namespace {

std::vector<CameraKeyframe> lookAtKeys() {
  return {{0.0, {0, 10, 30}, std::nullopt, vec3(0, 0, 0)},
          {1.5, {20, 12, 10}, std::nullopt, vec3(1, 0, 0)},
          {2.0, {25, 8, -5}, std::nullopt, vec3(2, 1, 0)},  // non-uniform spacing on purpose
          {4.0, {0, 5, -30}, std::nullopt, vec3(0, 2, 0)},
          {5.0, {-20, 6, -10}, std::nullopt, vec3(0, 0, 1)}};
}

std::vector<CameraKeyframe> rotationKeys() {
  std::vector<CameraKeyframe> keys;
  const float angles[] = {0.0f, 40.0f, 100.0f, 190.0f, 300.0f};
  for (int i = 0; i < 5; ++i) {
    const quat q = glm::angleAxis(glm::radians(angles[i]), glm::normalize(vec3(0.2f, 1.0f, 0.1f * float(i))));
    keys.push_back({double(i) * 1.25, vec3(float(i) * 3.0f, 1.0f, float(i * i)), q, std::nullopt});
  }
  return keys;
}

float quatDistance(const quat& a, const quat& b) { return 1.0f - std::abs(glm::dot(a, b)); }

TEST(CameraPath, PassesThroughKeyframes) {
  for (const auto& keys : {lookAtKeys(), rotationKeys()}) {
    auto curve = CameraPathCurve::create(keys);
    ASSERT_TRUE(curve.ok());
    for (const CameraKeyframe& k : keys) {
      const CameraPose p = curve->evaluate(k.time);
      EXPECT_NEAR(glm::length(p.position - k.position), 0.0f, 1e-4f) << "t=" << k.time;
      const quat expected = k.rotation ? glm::normalize(*k.rotation) : lookAtRotation(k.position, *k.lookAt);
      EXPECT_LT(quatDistance(p.rotation, expected), 1e-6f) << "t=" << k.time;
    }
  }
}

TEST(CameraPath, PositionIsC1AtInteriorKeys) {
  auto curve = CameraPathCurve::create(lookAtKeys());
  ASSERT_TRUE(curve.ok());
  const double h = 1e-2;
  for (size_t i = 1; i + 1 < curve->keys().size(); ++i) {
    const double t = curve->keys()[i].time;
    // Second-order one-sided differences: they agree to O(h^2) where the
    // curve is C1, and differ by O(1) at a kink.
    const vec3 left = (3.0f * curve->position(t) - 4.0f * curve->position(t - h) + curve->position(t - 2 * h)) / float(2 * h);
    const vec3 right = (-3.0f * curve->position(t) + 4.0f * curve->position(t + h) - curve->position(t + 2 * h)) / float(2 * h);
    EXPECT_LT(glm::length(left - right), 0.05f) << "key " << i << " left " << left.x << " right " << right.x;
    EXPECT_GT(glm::length(left), 1.0f);  // the camera is moving there
  }
}

TEST(CameraPath, LookAtOrientationIsSmooth) {
  auto curve = CameraPathCurve::create(lookAtKeys());
  ASSERT_TRUE(curve.ok());
  ASSERT_TRUE(curve->usesLookAt());
  const double h = 1e-3;
  for (size_t i = 1; i + 1 < curve->keys().size(); ++i) {
    const double t = curve->keys()[i].time;
    const vec3 f0 = curve->rotation(t - h) * vec3(0, 0, -1);
    const vec3 f1 = curve->rotation(t) * vec3(0, 0, -1);
    const vec3 f2 = curve->rotation(t + h) * vec3(0, 0, -1);
    EXPECT_LT(glm::length((f1 - f0) - (f2 - f1)) / float(h), 0.05f) << "forward direction kinks at key " << i;
  }
}

TEST(CameraPath, QuaternionsStayUnitAndContinuous) {
  for (const auto& keys : {lookAtKeys(), rotationKeys()}) {
    auto curve = CameraPathCurve::create(keys);
    ASSERT_TRUE(curve.ok());
    quat previous = curve->rotation(curve->startTime());
    for (int i = 0; i <= 2000; ++i) {
      const double t = curve->startTime() + curve->duration() * i / 2000.0;
      const quat q = curve->rotation(t);
      EXPECT_NEAR(glm::length(glm::vec4(q.x, q.y, q.z, q.w)), 1.0f, 1e-5f);
      EXPECT_LT(quatDistance(q, previous), 2e-3f) << "jump at t=" << t;
      previous = q;
    }
  }
}

TEST(CameraPath, HoldsBeforeFirstAndAfterLastKey) {
  auto curve = CameraPathCurve::create(rotationKeys());
  ASSERT_TRUE(curve.ok());
  const auto& keys = curve->keys();
  EXPECT_EQ(curve->position(-10.0), keys.front().position);
  EXPECT_EQ(curve->position(1e6), keys.back().position);
  EXPECT_LT(quatDistance(curve->rotation(-1.0), glm::normalize(*keys.front().rotation)), 1e-7f);
  EXPECT_LT(quatDistance(curve->rotation(99.0), glm::normalize(*keys.back().rotation)), 1e-7f);
}

TEST(CameraPath, SingleKeyframeIsAStillCamera) {
  auto curve = CameraPathCurve::create({{3.0, {1, 2, 3}, std::nullopt, vec3(0, 0, 0)}});
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->position(0.0), vec3(1, 2, 3));
  EXPECT_EQ(curve->position(7.0), vec3(1, 2, 3));
  EXPECT_EQ(curve->duration(), 0.0);
}

TEST(CameraPath, InvalidKeysAreErrors) {
  EXPECT_FALSE(CameraPathCurve::create({}).ok());
  auto same = CameraPathCurve::create({{0.0, {0, 0, 0}, std::nullopt, vec3(1, 0, 0)},
                                       {0.0, {1, 0, 0}, std::nullopt, vec3(2, 0, 0)}});
  ASSERT_FALSE(same.ok());
  EXPECT_NE(same.error().format().find("increase"), std::string::npos);
  auto coincident = CameraPathCurve::create({{0.0, {1, 1, 1}, std::nullopt, vec3(1, 1, 1)}});
  EXPECT_FALSE(coincident.ok());
  auto orientationless = CameraPathCurve::create({{0.0, {1, 1, 1}, std::nullopt, std::nullopt}});
  EXPECT_FALSE(orientationless.ok());
}

TEST(CameraPath, FileRoundTripAndErrors) {
  auto curve = CameraPathCurve::create(lookAtKeys());
  ASSERT_TRUE(curve.ok());
  auto reparsed = parseCameraPath(cameraPathToJson(*curve), "path.json");
  ASSERT_TRUE(reparsed.ok()) << reparsed.error().format();
  for (double t = 0.0; t <= 5.0; t += 0.37)
    EXPECT_NEAR(glm::length(reparsed->position(t) - curve->position(t)), 0.0f, 1e-4f);

  struct Case {
    const char* text;
    const char* fragment;
  };
  const Case cases[] = {
      {R"({"keyframes": [{"time": 0, "position": [0,0,0], "lookAt": [0,0,-1]}, {"time": "1", "position": [1,0,0], "lookAt": [0,0,-1]}]})",
       "path.json: /keyframes/1/time: expected a number, got a string"},
      {R"({"keyframes": [{"time": 0, "position": [0,0], "lookAt": [0,0,-1]}]})",
       "/keyframes/0/position: expected an array of 3 numbers"},
      {R"({"keyframes": [{"time": 1, "position": [0,0,0], "lookAt": [0,0,-1]}, {"time": 0.5, "position": [1,0,0], "lookAt": [0,0,-1]}]})",
       "/keyframes/1/time: times must increase strictly"},
      {R"({"keyframes": [{"time": 0, "position": [0,0,0]}]})", "/keyframes/0: missing key 'lookAt'"},
      {R"({"keyframes": [{"time": 0, "position": [0,0,0], "lookat": [0,0,1]}]})",
       "/keyframes/0/lookat: unknown key 'lookat'"},
      {R"({"keyframes": []})", "/keyframes: needs at least one keyframe"},
      {R"({"frames": []})", "missing key 'keyframes'"},
      {R"({"keyframes": [}})", "path.json: line 1, column 16"},
  };
  for (const Case& c : cases) {
    auto r = parseCameraPath(c.text, "path.json");
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_NE(r.error().format().find(c.fragment), std::string::npos)
        << "expected '" << c.fragment << "' in:\n" << r.error().format();
  }
}

}  // namespace
}  // namespace nimbus
