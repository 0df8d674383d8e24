#include "nimbus/engine/camera_path.h"

#include <sstream>

#include <nlohmann/json.hpp>

#include "nimbus/engine/json_reader.h"

namespace nimbus {

namespace {

bool finite(const vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// Logarithm and exponential of unit quaternions, as pure quaternions (w = 0).
quat quatLog(const quat& q) {
  const vec3 v(q.x, q.y, q.z);
  const float s = glm::length(v);
  if (s < 1.0e-7f) return quat(0.0f, 0.0f, 0.0f, 0.0f);
  const float angle = std::atan2(s, q.w);
  const vec3 r = v * (angle / s);
  return quat(0.0f, r.x, r.y, r.z);
}

quat quatExp(const quat& q) {
  const vec3 v(q.x, q.y, q.z);
  const float a = glm::length(v);
  if (a < 1.0e-7f) return quat(1.0f, v.x, v.y, v.z);
  const vec3 r = v * (std::sin(a) / a);
  return quat(std::cos(a), r.x, r.y, r.z);
}

quat add(const quat& a, const quat& b) { return quat(a.w + b.w, a.x + b.x, a.y + b.y, a.z + b.z); }
quat scale(const quat& a, float s) { return quat(a.w * s, a.x * s, a.y * s, a.z * s); }

vec3 hermite(const vec3& p0, const vec3& m0, const vec3& p1, const vec3& m1, float h, float u) {
  const float u2 = u * u, u3 = u2 * u;
  const float h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u;
  const float h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
  return h00 * p0 + (h10 * h) * m0 + h01 * p1 + (h11 * h) * m1;
}

std::vector<vec3> catmullRomTangents(const std::vector<CameraKeyframe>& keys, const std::vector<vec3>& points) {
  const size_t n = points.size();
  std::vector<vec3> m(n, vec3(0.0f));
  if (n < 2) return m;
  for (size_t i = 0; i < n; ++i) {
    const size_t a = i == 0 ? 0 : i - 1;
    const size_t b = i + 1 == n ? n - 1 : i + 1;
    m[i] = (points[b] - points[a]) / float(keys[b].time - keys[a].time);
  }
  return m;
}

}  // namespace

quat lookAtRotation(const vec3& eye, const vec3& target) {
  const vec3 f = glm::normalize(target - eye);
  vec3 up(0.0f, 1.0f, 0.0f);
  if (std::abs(glm::dot(f, up)) > 0.9999f) up = vec3(0.0f, 0.0f, 1.0f);
  const vec3 right = glm::normalize(glm::cross(f, up));
  const vec3 trueUp = glm::cross(right, f);
  return glm::normalize(glm::quat_cast(mat3(right, trueUp, -f)));
}

Result<CameraPathCurve> CameraPathCurve::create(std::vector<CameraKeyframe> keys, const std::string& source) {
  Error errors;
  auto fail = [&](size_t i, const std::string& message) {
    errors.add({source, "keyframe " + std::to_string(i), message});
  };
  if (keys.empty()) return Error(source, "", "a camera path needs at least one keyframe");
  bool allLookAt = true;
  for (size_t i = 0; i < keys.size(); ++i) {
    const CameraKeyframe& k = keys[i];
    if (!std::isfinite(k.time)) fail(i, "time is not finite");
    if (i > 0 && !(k.time > keys[i - 1].time)) fail(i, "times must increase strictly");
    if (!finite(k.position)) fail(i, "position is not finite");
    if (!k.rotation && !k.lookAt) fail(i, "needs a rotation or a lookAt target");
    if (k.lookAt && (!finite(*k.lookAt) || glm::length(*k.lookAt - k.position) < 1.0e-6f))
      fail(i, "lookAt target must be finite and differ from the position");
    if (k.rotation && !(glm::length(glm::vec4(k.rotation->x, k.rotation->y, k.rotation->z, k.rotation->w)) > 1e-6f))
      fail(i, "rotation quaternion must not be zero");
    allLookAt = allLookAt && k.lookAt.has_value();
  }
  if (!errors.empty()) return errors;

  CameraPathCurve c;
  c.keys_ = std::move(keys);
  c.useLookAt_ = allLookAt;
  std::vector<vec3> positions, targets;
  for (const CameraKeyframe& k : c.keys_) {
    positions.push_back(k.position);
    if (allLookAt) targets.push_back(*k.lookAt);
  }
  c.positionTangents_ = catmullRomTangents(c.keys_, positions);
  if (allLookAt) c.targetTangents_ = catmullRomTangents(c.keys_, targets);

  // Rotations for squad: explicit ones, or from look-at; on one hemisphere.
  for (size_t i = 0; i < c.keys_.size(); ++i) {
    const CameraKeyframe& k = c.keys_[i];
    quat q = k.rotation ? glm::normalize(*k.rotation) : lookAtRotation(k.position, *k.lookAt);
    if (i > 0 && glm::dot(q, c.rotations_.back()) < 0.0f) q = -q;
    c.rotations_.push_back(q);
  }
  const size_t n = c.rotations_.size();
  c.squadControls_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    if (i == 0 || i + 1 == n) {
      c.squadControls_[i] = c.rotations_[i];
      continue;
    }
    const quat inv = glm::inverse(c.rotations_[i]);
    const quat sum = add(quatLog(inv * c.rotations_[i + 1]), quatLog(inv * c.rotations_[i - 1]));
    c.squadControls_[i] = glm::normalize(c.rotations_[i] * quatExp(scale(sum, -0.25f)));
  }
  return c;
}

size_t CameraPathCurve::segmentFor(double time) const {
  // Largest i with keys_[i].time <= time, limited to the last segment.
  size_t lo = 0, hi = keys_.size() - 1;
  while (hi - lo > 1) {
    const size_t mid = (lo + hi) / 2;
    if (keys_[mid].time <= time)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

vec3 CameraPathCurve::position(double time) const {
  if (keys_.size() == 1 || time <= startTime()) return keys_.front().position;
  if (time >= endTime()) return keys_.back().position;
  const size_t i = segmentFor(time);
  const float h = float(keys_[i + 1].time - keys_[i].time);
  const float u = float((time - keys_[i].time) / (keys_[i + 1].time - keys_[i].time));
  return hermite(keys_[i].position, positionTangents_[i], keys_[i + 1].position, positionTangents_[i + 1], h, u);
}

quat CameraPathCurve::rotation(double time) const {
  if (useLookAt_) {
    vec3 target;
    if (keys_.size() == 1 || time <= startTime()) {
      target = *keys_.front().lookAt;
    } else if (time >= endTime()) {
      target = *keys_.back().lookAt;
    } else {
      const size_t i = segmentFor(time);
      const float h = float(keys_[i + 1].time - keys_[i].time);
      const float u = float((time - keys_[i].time) / (keys_[i + 1].time - keys_[i].time));
      target = hermite(*keys_[i].lookAt, targetTangents_[i], *keys_[i + 1].lookAt, targetTangents_[i + 1], h, u);
    }
    const vec3 eye = position(time);
    if (glm::length(target - eye) < 1.0e-6f) return rotations_[segmentFor(time)];
    return lookAtRotation(eye, target);
  }
  if (keys_.size() == 1 || time <= startTime()) return rotations_.front();
  if (time >= endTime()) return rotations_.back();
  const size_t i = segmentFor(time);
  const float u = float((time - keys_[i].time) / (keys_[i + 1].time - keys_[i].time));
  const quat a = glm::slerp(rotations_[i], rotations_[i + 1], u);
  const quat b = glm::slerp(squadControls_[i], squadControls_[i + 1], u);
  return glm::normalize(glm::slerp(a, b, 2.0f * u * (1.0f - u)));
}

CameraPose CameraPathCurve::evaluate(double time) const { return CameraPose{position(time), rotation(time)}; }

std::optional<CameraPathCurve> readCameraPath(JsonObjectReader& object) {
  JsonDiagnostics& diag = object.diagnostics();
  const size_t errorsBefore = diag.count();
  if (object.has("format")) {
    const std::string format = object.string("format", "");
    if (format != "nimbus-camera-path") object.error("format", "expected \"nimbus-camera-path\"");
  }
  if (object.has("version")) (void)object.integer("version", 1, 1, 1);
  std::vector<CameraKeyframe> keys;
  if (!object.has("keyframes")) object.error("", "missing key 'keyframes' (an array of {time, position, lookAt|rotation})");
  object.objects("keyframes", [&](JsonObjectReader& k, size_t i) {
    CameraKeyframe key;
    const std::optional<double> time = k.number("time");
    const std::optional<vec3> position = k.point("position");
    if (!time && !k.has("time")) k.error("", "missing key 'time' (seconds)");
    if (!position && !k.has("position")) k.error("", "missing key 'position' ([x, y, z] metres)");
    key.time = time.value_or(0.0);
    key.position = position.value_or(vec3(0.0f));
    if (time && !keys.empty() && !(key.time > keys.back().time))
      k.error("time", "times must increase strictly (previous keyframe is at " + std::to_string(keys.back().time) + ")");
    key.lookAt = k.point("lookAt");
    if (const auto r = k.numbers("rotation", 4)) key.rotation = quat(float((*r)[3]), float((*r)[0]), float((*r)[1]), float((*r)[2]));
    if (k.has("lookAt") && k.has("rotation")) k.error("rotation", "give either 'lookAt' or 'rotation', not both");
    if (!k.has("lookAt") && !k.has("rotation")) k.error("", "missing key 'lookAt' ([x, y, z]) or 'rotation' ([x, y, z, w])");
    if (key.lookAt && position && glm::length(*key.lookAt - key.position) < 1.0e-6f)
      k.error("lookAt", "target coincides with the position");
    if (key.rotation && glm::length(glm::vec4(key.rotation->x, key.rotation->y, key.rotation->z, key.rotation->w)) < 1e-6f)
      k.error("rotation", "quaternion must not be zero");
    k.finish();
    (void)i;
    keys.push_back(key);
  });
  if (object.has("keyframes") && keys.empty() && diag.count() == errorsBefore) object.error("keyframes", "needs at least one keyframe");
  std::optional<float> clamp;
  if (object.has("clampAboveTerrain")) clamp = float(object.numberInRange("clampAboveTerrain", 0.0, 0.0, 1e5));
  object.finish();
  if (diag.count() != errorsBefore) return std::nullopt;
  Result<CameraPathCurve> curve = CameraPathCurve::create(std::move(keys), diag.file());
  if (!curve) {
    for (const Diagnostic& d : curve.error().diagnostics()) diag.error(object.pointer("keyframes"), d.where + ": " + d.message);
    return std::nullopt;
  }
  curve->setClampAboveTerrain(clamp);
  return std::move(curve).value();
}

Result<CameraPathCurve> parseCameraPath(const std::string& text, const std::string& fileName) {
  Result<std::shared_ptr<JsonDocument>> doc = JsonDocument::parse(text, fileName);
  if (!doc) return doc.error();
  JsonDiagnostics diag(fileName);
  JsonObjectReader root((*doc)->root(), "", diag);
  std::optional<CameraPathCurve> curve = readCameraPath(root);
  if (!curve) return diag.errors();
  return std::move(*curve);
}

Result<CameraPathCurve> loadCameraPath(const std::filesystem::path& file) {
  Result<std::string> text = readTextFile(file);
  if (!text) return text.error();
  return parseCameraPath(*text, file.string());
}

std::string cameraPathToJson(const CameraPathCurve& curve) {
  nlohmann::json keys = nlohmann::json::array();
  for (const CameraKeyframe& k : curve.keys()) {
    nlohmann::json j;
    j["time"] = k.time;
    j["position"] = {k.position.x, k.position.y, k.position.z};
    if (k.lookAt) j["lookAt"] = {k.lookAt->x, k.lookAt->y, k.lookAt->z};
    if (k.rotation) j["rotation"] = {k.rotation->x, k.rotation->y, k.rotation->z, k.rotation->w};
    keys.push_back(j);
  }
  nlohmann::json root;
  root["format"] = "nimbus-camera-path";
  root["version"] = 1;
  root["keyframes"] = keys;
  if (curve.clampAboveTerrain()) root["clampAboveTerrain"] = *curve.clampAboveTerrain();
  return root.dump(2) + "\n";
}

}  // namespace nimbus
