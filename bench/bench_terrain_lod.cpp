// The terrain C-LOD's efficiency on issue 17's setting, the one libMini was
// measured on: the procedural 2049^2 field (10 m spacing, 1400 m height,
// seed 7), 20 cameras 300 to 2000 m above the ground looking 10 to 25
// degrees down, 1280x720 with a 50 degree vertical field of view, frustum
// culling on, the Terrain component's defaults otherwise (C = 8, tiles of
// 256 cells). Per pixel error: the visible triangles (not wholly outside
// the frustum) and all emitted, the screen error of
// every full-resolution sample in view against the mesh above or below it
// (the projected length of the vertical segment between them, in pixels;
// p99 and max pooled over the cameras), and the refinement and meshing
// times per frame. Triangles are also given for the 10 lowest and the 10
// highest cameras (the altitude trend).
// Run:
//   build/bin/nimbus_bench --benchmark_filter=TerrainLodEfficiency --benchmark_out=lod.json
//   python3 scripts/terrain-lod-plot.py lod.json docs/terrain-lod.svg
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "nimbus/content/terrain_sources.h"
#include "nimbus/engine/camera_path.h"
#include "nimbus/terrain/terrain.h"

namespace nimbus {
namespace {

const std::shared_ptr<const HeightField>& efficiencyField() {
  static const std::shared_ptr<const HeightField> field = [] {
    ProceduralTerrainParams p;
    p.size = 2049;
    p.spacing = 10.0f;
    p.height = 1400.0f;
    p.seed = 7;
    return std::shared_ptr<const HeightField>(*makeProceduralTerrain(p));
  }();
  return field;
}

// 20 cameras, altitudes evenly from 300 to 2000 m above the ground under
// them, over the middle half of the field, random headings.
std::vector<CameraView> efficiencyCameras(const HeightField& f) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> u(0.25f, 0.75f), pitch(10.0f, 25.0f), yaw(0.0f, 360.0f);
  std::vector<CameraView> out;
  for (int k = 0; k < 20; ++k) {
    CameraView cam;
    cam.width = 1280;
    cam.height = 720;
    cam.verticalFovRadians = glm::radians(50.0f);
    const float x = u(rng) * f.extent().x, z = u(rng) * f.extent().y;
    const float ground = f.sample(x / f.spacing().x, z / f.spacing().y);
    const float altitude = 300.0f + 1700.0f * float(k) / 19.0f;
    const float p = glm::radians(pitch(rng)), y = glm::radians(yaw(rng));
    cam.position = vec3(x, ground + altitude, z);
    const vec3 forward(std::cos(p) * std::sin(y), -std::sin(p), std::cos(p) * std::cos(y));
    cam.rotation = lookAtRotation(cam.position, cam.position + forward);
    out.push_back(cam);
  }
  return out;
}

// The mesh's height at every sample it covers (NaN elsewhere), rasterising
// its triangles over the sample grid.
void meshHeights(const TerrainMesh& mesh, const HeightField& f, std::vector<float>& out) {
  const int n = f.size();
  out.assign(size_t(n) * size_t(n), NAN);
  const vec2 sp = f.spacing();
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

// Screen errors of the samples in view, into a histogram of 1/256 px bins.
struct ErrorHistogram {
  static constexpr float kBin = 1.0f / 256.0f;
  std::vector<uint64_t> bins = std::vector<uint64_t>(256 * 64, 0);
  uint64_t count = 0;
  float largest = 0.0f;
  void add(float e) {
    bins[std::min(bins.size() - 1, size_t(e / kBin))] += 1;
    ++count;
    largest = std::max(largest, e);
  }
  float quantile(double q) const {
    const uint64_t want = uint64_t(std::ceil(q * double(count)));
    uint64_t seen = 0;
    for (size_t b = 0; b < bins.size(); ++b)
      if ((seen += bins[b]) >= want) return float(b + 1) * kBin;
    return largest;
  }
};

void addScreenErrors(const CameraView& cam, const HeightField& f, const std::vector<float>& approx,
                     ErrorHistogram& hist) {
  const int n = f.size();
  const vec3 fwd = cam.forward(), right = cam.right(), up = cam.up();
  const float tanY = std::tan(0.5f * cam.verticalFovRadians);
  const float focal = 0.5f * float(cam.height) / tanY;
  auto project = [&](const vec3& q, float& z) {
    const vec3 d = q - cam.position;
    z = glm::dot(d, fwd);
    return vec2(focal * glm::dot(d, right) / z, focal * glm::dot(d, up) / z);
  };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const float m = approx[size_t(j) * size_t(n) + size_t(i)];
      if (std::isnan(m)) continue;
      const vec3 truth(float(i) * f.spacing().x, f.at(i, j), float(j) * f.spacing().y);
      float z;
      const vec2 a = project(truth, z);
      if (z < cam.nearPlane || std::abs(a.x) > 0.5f * float(cam.width) || std::abs(a.y) > 0.5f * float(cam.height))
        continue;
      float zm;
      const vec2 b = project(vec3(truth.x, m, truth.z), zm);
      hist.add(zm > 0.0f ? glm::length(a - b) : 1e30f);
    }
}

void BM_TerrainLodEfficiency(benchmark::State& state) {
  const std::shared_ptr<const HeightField>& field = efficiencyField();
  const HeightField& f = *field;
  const std::vector<CameraView> cameras = efficiencyCameras(f);
  const Terrain defaults;
  TerrainLodParams base = defaults.lod;
  if (state.range(1) > 0) base.minimumAccuracy = float(state.range(1));
  TerrainLod lod(field, nullptr, base.minimumAccuracy);
  const float pixelError = float(state.range(0)) / 10.0f;
  TerrainMesh mesh;
  std::vector<float> approx;
  for (auto _ : state) {
    ErrorHistogram hist;
    double refineMs = 0.0, meshMs = 0.0, triangles = 0.0, emitted = 0.0, low = 0.0, high = 0.0;
    for (size_t k = 0; k < cameras.size(); ++k) {
      const CameraView& cam = cameras[k];
      TerrainLodParams params = base;
      params.accuracy = pixelAccuracy(pixelError, params.minimumAccuracy, cam.height, cam.verticalFovRadians);
      TerrainCulling culling;
      culling.planes = terrainFrustumPlanes(cam, vec3(0.0f));
      // The default: the sun overhead, so culling keeps only the view's nodes
      // (and what lies straight below them).
      // Warm: the frame before at this camera (as in a flight, whose frames
      // differ little), then the timed frame.
      lod.update(cam.position, params, &culling);
      lod.mesh(cam.position, defaults.tileSize / 2, false, mesh);
      const auto t0 = std::chrono::steady_clock::now();
      lod.update(cam.position, params, &culling);
      const auto t1 = std::chrono::steady_clock::now();
      lod.mesh(cam.position, defaults.tileSize / 2, false, mesh);
      const auto t2 = std::chrono::steady_clock::now();
      refineMs += std::chrono::duration<double, std::milli>(t1 - t0).count();
      meshMs += std::chrono::duration<double, std::milli>(t2 - t1).count();
      state.PauseTiming();
      // Visible: a triangle not wholly outside one of the frustum's planes.
      double tris = 0.0;
      for (const TerrainTile& t : mesh.tiles)
        for (size_t i = 0; i < t.indices.size(); i += 3) {
          bool outside = false;
          for (const vec4& pl : culling.planes) {
            bool all = true;
            for (int v = 0; v < 3 && all; ++v) all = glm::dot(vec3(pl), t.positions[t.indices[i + v]] + t.origin) < pl.w;
            outside = outside || all;
          }
          tris += outside ? 0.0 : 1.0;
        }
      triangles += tris;
      emitted += double(mesh.triangles());
      (k < cameras.size() / 2 ? low : high) += tris;
      meshHeights(mesh, f, approx);
      addScreenErrors(cam, f, approx, hist);
      state.ResumeTiming();
    }
    const double n = double(cameras.size());
    state.counters["triangles"] = triangles / n;
    state.counters["emitted"] = emitted / n;
    state.counters["triangles_low"] = low / (0.5 * n);
    state.counters["triangles_high"] = high / (0.5 * n);
    state.counters["p99_px"] = hist.quantile(0.99);
    state.counters["max_px"] = hist.largest;
    state.counters["refine_ms"] = refineMs / n;
    state.counters["mesh_ms"] = meshMs / n;
    state.counters["refine_ns_per_triangle"] = 1e6 * refineMs / std::max(1.0, emitted);
  }
}
BENCHMARK(BM_TerrainLodEfficiency)
    ->ArgNames({"px10", "C"})  // C 0: the default (8)
    ->ArgsProduct({{5, 10, 20, 40, 80}, {0}})
    ->ArgsProduct({{10, 20, 40}, {2, 4, 16}})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nimbus
