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

#include "nimbus/content/terrain_sources.h"
#include "nimbus/terrain/lod_error.h"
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

void BM_TerrainLodEfficiency(benchmark::State& state) {
  const std::shared_ptr<const HeightField>& field = efficiencyField();
  const HeightField& f = *field;
  const std::vector<CameraView> cameras = terrainEfficiencyCameras(f);
  const Terrain defaults;
  TerrainLodParams base = defaults.lod;
  if (state.range(1) > 0) base.minimumAccuracy = float(state.range(1));
  TerrainLod lod(field, nullptr, base.minimumAccuracy);
  const float pixelError = float(state.range(0)) / 10.0f;
  TerrainMesh mesh;
  std::vector<float> approx;
  for (auto _ : state) {
    ScreenErrorHistogram hist;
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
      meshHeightsAtSamples(mesh, f, approx);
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
