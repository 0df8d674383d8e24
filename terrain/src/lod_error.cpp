#include "nimbus/terrain/lod_error.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "nimbus/engine/camera_path.h"

namespace nimbus {

void meshHeightsAtSamples(const TerrainMesh& mesh, const HeightField& field, std::vector<float>& out) {
  const int n = field.size();
  out.assign(size_t(n) * size_t(n), NAN);
  const vec2 sp = field.spacing();
  for (const TerrainTile& t : mesh.tiles)
    for (size_t k = 0; k < t.indices.size(); k += 3) {
      vec3 p[3];
      for (int v = 0; v < 3; ++v) {
        const vec3 q = t.positions[t.indices[k + v]] + t.origin;
        p[v] = vec3(q.x / sp.x, q.y, q.z / sp.y);
      }
      const int i0 = std::max(0, int(std::floor(std::min({p[0].x, p[1].x, p[2].x}))));
      const int i1 = std::min(n - 1, int(std::ceil(std::max({p[0].x, p[1].x, p[2].x}))));
      const int j0 = std::max(0, int(std::floor(std::min({p[0].z, p[1].z, p[2].z}))));
      const int j1 = std::min(n - 1, int(std::ceil(std::max({p[0].z, p[1].z, p[2].z}))));
      const float det = (p[1].x - p[0].x) * (p[2].z - p[0].z) - (p[2].x - p[0].x) * (p[1].z - p[0].z);
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) {
          const float b1 = ((float(i) - p[0].x) * (p[2].z - p[0].z) - (p[2].x - p[0].x) * (float(j) - p[0].z)) / det;
          const float b2 = ((p[1].x - p[0].x) * (float(j) - p[0].z) - (float(i) - p[0].x) * (p[1].z - p[0].z)) / det;
          if (b1 < -1e-5f || b2 < -1e-5f || b1 + b2 > 1.0f + 1e-5f) continue;
          out[size_t(j) * size_t(n) + size_t(i)] = p[0].y + b1 * (p[1].y - p[0].y) + b2 * (p[2].y - p[0].y);
        }
    }
}

void ScreenErrorHistogram::add(float pixels) {
  bins[std::min(bins.size() - 1, size_t(std::max(0.0f, pixels) / kBin))] += 1;
  ++count;
  largest = std::max(largest, pixels);
}

float ScreenErrorHistogram::quantile(double q) const {
  const uint64_t want = uint64_t(std::ceil(q * double(count)));
  uint64_t seen = 0;
  for (size_t b = 0; b < bins.size(); ++b)
    if ((seen += bins[b]) >= want) return std::min(largest, float(b + 1) * kBin);
  return largest;
}

void addScreenErrors(const CameraView& cam, const HeightField& field, const std::vector<float>& meshHeights,
                     ScreenErrorHistogram& out) {
  const int n = field.size();
  const vec3 fwd = cam.forward(), right = cam.right(), up = cam.up();
  const float focal = 0.5f * float(cam.height) / std::tan(0.5f * cam.verticalFovRadians);
  auto project = [&](const vec3& q, float& z) {
    const vec3 d = q - cam.position;
    z = glm::dot(d, fwd);
    return vec2(focal * glm::dot(d, right) / z, focal * glm::dot(d, up) / z);
  };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const float m = meshHeights[size_t(j) * size_t(n) + size_t(i)];
      if (std::isnan(m)) continue;
      const vec3 truth(float(i) * field.spacing().x, field.at(i, j), float(j) * field.spacing().y);
      float z;
      const vec2 a = project(truth, z);
      if (z < cam.nearPlane || std::abs(a.x) > 0.5f * float(cam.width) || std::abs(a.y) > 0.5f * float(cam.height))
        continue;
      float zm;
      const vec2 b = project(vec3(truth.x, m, truth.z), zm);
      out.add(zm > 0.0f ? glm::length(a - b) : 1e30f);
    }
}

std::vector<CameraView> terrainEfficiencyCameras(const HeightField& field, int count) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> u(0.25f, 0.75f), pitch(10.0f, 25.0f), yaw(0.0f, 360.0f);
  std::vector<CameraView> out;
  for (int k = 0; k < count; ++k) {
    CameraView cam;
    cam.width = 1280;
    cam.height = 720;
    cam.verticalFovRadians = glm::radians(50.0f);
    const float x = u(rng) * field.extent().x, z = u(rng) * field.extent().y;
    const float ground = field.sample(x / field.spacing().x, z / field.spacing().y);
    const float altitude = 300.0f + 1700.0f * float(k) / float(std::max(1, count - 1));
    const float p = glm::radians(pitch(rng)), y = glm::radians(yaw(rng));
    cam.position = vec3(x, ground + altitude, z);
    const vec3 forward(std::cos(p) * std::sin(y), -std::sin(p), std::cos(p) * std::cos(y));
    cam.rotation = lookAtRotation(cam.position, cam.position + forward);
    out.push_back(cam);
  }
  return out;
}

}  // namespace nimbus
