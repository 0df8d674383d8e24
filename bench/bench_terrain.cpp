// Terrain and ground fog in paper 004 Sec. 6's configuration: a 2049^2
// height field (20.5 km) with valley fog and a 20 s flight over it and down
// into the fog (builtin:terrain). Per frame: C-LOD refinement, the morphed
// mesh, the Embree tile update (meshes of changed tiles) and BVH commit,
// surface rays, fog tetrahedra and their projection, and the whole frame;
// triangles, tiles rebuilt and fog tetrahedra as counters. Also the whole
// default scene (terrain, fog, clouds, volume actor) over its last 18 s.
// Run:
//   build/bin/nimbus_bench --benchmark_filter='Terrain|WholeScene' --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <chrono>

#include "bench_support.h"
#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/engine/renderer.h"
#include "nimbus/terrain/module.h"
#include "nimbus/clouds/module.h"
#include "nimbus/volumes/module.h"

namespace nimbus {
namespace {

Engine& terrainEngine() {
  static std::unique_ptr<Engine> engine = [] {
    TerrainTestScene s = makeTerrainFlythroughScene(2049, 20.0);
    auto e = std::make_unique<Engine>(std::move(s.registry));
    registerTerrainSystems(*e);
    registerCloudsSystems(*e);
    registerVolumesSystems(*e);
    return e;
  }();
  return *engine;
}

struct Totals {
  double refine = 0, mesh = 0, tiles = 0, commit = 0, trace = 0, fog = 0, fogBuild = 0, fogRaster = 0, frame = 0;
  double triangles = 0, rebuilt = 0, tetrahedra = 0, fragments = 0;
};

void runFrames(benchmark::State& state, Engine& engine, const std::vector<double>& times, int width) {
  const int height = width * 9 / 16;
  Renderer renderer;
  bench::warmUp(engine, renderer, times, width, height);
  Totals s;
  size_t i = 0;
  for (auto _ : state) {
    const bench::TimedFrame r = bench::renderTimed(engine, renderer, i, times[i % times.size()], width, height, &state);
    const FrameProfile& f = r.profile;
    s.refine += r.entry("view/terrainRefine");
    s.mesh += r.entry("view/terrainMesh");
    s.tiles += r.entry("view/terrainTiles");
    s.commit += r.entry("render/surfaces/commit");
    s.trace += r.entry("render/surfaces/trace");
    s.fog += r.entry("render/media/prepare");
    s.fogBuild += f.counter("fog/tetrahedraBuildMs");
    s.fogRaster += f.counter("fog/projectionRasterMs");
    s.triangles += f.counter("terrain/triangles");
    s.rebuilt += f.counter("terrain/tilesRebuilt");
    s.tetrahedra += f.counter("fog/tetrahedra");
    s.fragments += f.counter("fog/fragments");
    s.frame += r.milliseconds;
    ++i;
  }
  const double n = double(std::max<size_t>(i, 1));
  state.counters["refine_ms"] = s.refine / n;
  state.counters["mesh_ms"] = s.mesh / n;
  state.counters["tiles_ms"] = s.tiles / n;
  state.counters["embree_commit_ms"] = s.commit / n;
  state.counters["trace_cpu_ms"] = s.trace / n;
  state.counters["media_prepare_ms"] = s.fog / n;
  state.counters["fog_tets_ms"] = s.fogBuild / n;
  state.counters["fog_raster_ms"] = s.fogRaster / n;
  state.counters["frame_ms"] = s.frame / n;
  state.counters["triangles"] = s.triangles / n;
  state.counters["tiles_rebuilt"] = s.rebuilt / n;
  state.counters["fog_tets"] = s.tetrahedra / n;
  state.counters["fog_fragments"] = s.fragments / n;
}

// Args: width (height = width * 9 / 16), threads, pixel error x 10, fog (1
// projected, 2 emissive), res (the fog's resolution divisor: 1 full, 2 half,
// the default, 4 quarter).
void BM_TerrainFrame(benchmark::State& state) {
  ParallelismLimit threads(int(state.range(1)));
  Engine& engine = terrainEngine();
  const int fogMode = int(state.range(3));
  engine.registry().view<Terrain>().each([&](Entity, Terrain& t) { t.pixelError = float(state.range(2)) / 10.0f; });
  engine.registry().view<GroundFog>().each(
      [&](Entity, GroundFog& f) {
        f.render = fogMode == 2 ? FogRender::Emissive : FogRender::Projected;
        f.resolution = ProjectionResolution(int(state.range(4)));
      });
  std::vector<double> times;
  for (int i = 0; i < 16; ++i) times.push_back(20.0 * (i + 0.5) / 16.0);
  runFrames(state, engine, times, int(state.range(0)));
}
BENCHMARK(BM_TerrainFrame)
    ->ArgNames({"width", "threads", "px10", "fog", "res"})
    ->ArgsProduct({{640, 1280}, {1, 2}, {20}, {1}, {2}})
    ->Args({640, 2, 20, 2, 2})
    ->ArgsProduct({{640}, {2}, {5, 10, 40, 80}, {1}, {2}})
    ->ArgsProduct({{640}, {2}, {20}, {1}, {1, 4}})
    ->Iterations(16)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The whole default scene over t = 12..30 s (out of the level, through the
// clouds, over the mountains, into the fog): the paper's full scene.
void BM_WholeSceneFrame(benchmark::State& state) {
  ParallelismLimit threads(int(state.range(1)));
  static std::unique_ptr<Engine> engine = createEngine(makeDefaultScene());
  std::vector<double> times;
  for (int i = 0; i < 16; ++i) times.push_back(12.0 + 18.0 * (i + 0.5) / 16.0);
  runFrames(state, *engine, times, int(state.range(0)));
}
BENCHMARK(BM_WholeSceneFrame)
    ->ArgNames({"width", "threads"})
    ->ArgsProduct({{640, 1280}, {1, 2}})
    ->Iterations(16)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nimbus
