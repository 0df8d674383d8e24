// Camera paths: keyframes in time, interpolated smoothly.
//
// Positions follow a cubic Hermite spline with Catmull-Rom tangents computed
// for non-uniform key times (m_i = (p_{i+1} - p_{i-1}) / (t_{i+1} - t_{i-1}),
// one-sided at the ends), so position is C1 in time and passes through every
// key. Orientation:
// - when every key gives a look-at target, the target follows the same
//   spline and the orientation is built from position and target with +Y up
//   (C1, never rolls);
// - otherwise keys give rotations (a look-at key is turned into one) and
//   orientation is interpolated by squad (Shoemake), with neighbouring
//   quaternions moved to the same hemisphere.
// Before the first key the path holds the first pose; after the last it holds
// the last pose.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/result.h"

namespace nimbus {

struct CameraKeyframe {
  double time = 0.0;  // seconds
  vec3 position{0.0f};
  std::optional<quat> rotation;  // camera to world
  std::optional<vec3> lookAt;    // world-space target
};

struct CameraPose {
  vec3 position{0.0f};
  quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
};

// Rotation that makes a camera at `eye` look at `target` with +Y up (falls
// back to +Z up when looking straight up or down).
quat lookAtRotation(const vec3& eye, const vec3& target);

class CameraPathCurve {
 public:
  // Validates the keys: at least one, finite values, strictly increasing
  // times, each with a rotation or a look-at target that differs from its
  // position. `source` names the file for messages.
  static Result<CameraPathCurve> create(std::vector<CameraKeyframe> keys, const std::string& source = "");

  CameraPose evaluate(double time) const;
  vec3 position(double time) const;
  quat rotation(double time) const;

  double startTime() const { return keys_.front().time; }
  double endTime() const { return keys_.back().time; }
  double duration() const { return endTime() - startTime(); }
  const std::vector<CameraKeyframe>& keys() const { return keys_; }
  bool usesLookAt() const { return useLookAt_; }
  // Metres the camera is to keep above any terrain (the path member
  // "clampAboveTerrain"). evaluate() ignores it: the engine knows no terrain;
  // content's clampPathAboveTerrain (path_check.h) applies it when a scene's
  // engine is created or a path is put on its camera.
  std::optional<float> clampAboveTerrain() const { return clampAboveTerrain_; }
  void setClampAboveTerrain(std::optional<float> metres) { clampAboveTerrain_ = metres; }

 private:
  CameraPathCurve() = default;
  size_t segmentFor(double time) const;  // i such that keys_[i].time <= time < keys_[i+1].time

  std::vector<CameraKeyframe> keys_;
  std::vector<vec3> positionTangents_;  // per key, metres per second
  std::vector<vec3> targetTangents_;
  std::vector<quat> rotations_;         // hemisphere-aligned
  std::vector<quat> squadControls_;     // Shoemake's s_i
  bool useLookAt_ = false;
  std::optional<float> clampAboveTerrain_;
};

class JsonObjectReader;

// Reads the members of a camera-path object ("keyframes", and "format" /
// "version" when present) and validates them; problems are reported through
// the reader's diagnostics with JSON pointers, and nullopt is returned.
std::optional<CameraPathCurve> readCameraPath(JsonObjectReader& object);

// Camera path file (JSON, docs/camera-path-format.md).
Result<CameraPathCurve> loadCameraPath(const std::filesystem::path& file);
Result<CameraPathCurve> parseCameraPath(const std::string& text, const std::string& fileName);
std::string cameraPathToJson(const CameraPathCurve& curve);

}  // namespace nimbus
