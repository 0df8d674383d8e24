// Clouds in paper 004's configuration: a 513x65x513 cumulus field (83.9
// million tetrahedra at full resolution) and a 20 s flight towards it,
// through its densest cloud and out above it. Per frame, the C-LOD
// refinement and the morphed mesh (view), the projection of its
// tetrahedra (prepare) and the whole frame, at 640x360 and 1280x720 on 1
// and 2 threads, along the flight and with the camera inside the cloud;
// tetrahedra per frame as counters. Run:
//   build/bin/nimbus_bench --benchmark_filter=Cloud --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <chrono>

#include "bench_support.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/engine/renderer.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/clouds/cloud_medium.h"
#include "nimbus/clouds/module.h"

namespace nimbus {
namespace {

Engine& paperClouds() {
  static std::unique_ptr<Engine> engine = [] {
    CloudTestScene s = makeCloudFlythroughScene({513, 65, 513}, 20.0);
    auto e = std::make_unique<Engine>(std::move(s.registry));
    registerCloudsSystems(*e);
    return e;
  }();
  return *engine;
}

void configure(Engine& engine, CloudRenderMode mode, float accuracy,
               ProjectionResolution resolution = Cloud{}.resolution) {
  engine.registry().view<Cloud>().each([&](Entity, Cloud& c) {
    c.render = mode;
    c.lod.accuracy = accuracy;
    c.resolution = resolution;
  });
}

// Args: width (height = width * 9 / 16), threads, inside (0: along the flight,
// 1: inside the cloud), exact (0: PT, 1: ray), c (the C-LOD accuracy), res
// (the projection's resolution divisor: 1 full, 2 half, the default, 4 quarter).
void BM_CloudFrame(benchmark::State& state) {
  const int width = int(state.range(0)), height = width * 9 / 16;
  ParallelismLimit threads(int(state.range(1)));
  const bool inside = state.range(2) != 0;
  const CloudRenderMode mode = state.range(3) ? CloudRenderMode::RayCast : CloudRenderMode::Projected;
  Engine& engine = paperClouds();
  configure(engine, mode, float(state.range(4)), ProjectionResolution(int(state.range(5))));
  Renderer renderer;
  // 16 frames along the flight, or 16 around the densest point (t = 10 s).
  std::vector<double> times;
  for (int i = 0; i < 16; ++i) times.push_back(inside ? 9.6 + 0.05 * i : 20.0 * (i + 0.5) / 16.0);
  bench::warmUp(engine, renderer, times, width, height);
  double refine = 0.0, mesh = 0.0, project = 0.0, frameMs = 0.0, tets = 0.0, projected = 0.0, fragments = 0.0, skipped = 0.0, setup = 0.0, raster = 0.0;
  size_t i = 0;
  for (auto _ : state) {
    const bench::TimedFrame r = bench::renderTimed(engine, renderer, i, times[i % times.size()], width, height, &state);
    const FrameProfile& f = r.profile;
    refine += r.entry("view/cloudRefine");
    mesh += r.entry("view/cloudMesh");
    project += r.entry("render/media/prepare");
    frameMs += r.milliseconds;
    tets += f.counter("clouds/tetrahedra");
    projected += f.counter("clouds/projectedTetrahedra");
    fragments += f.counter("clouds/fragments");
    skipped += f.counter("clouds/terminatedFragments");
    setup += f.counter("clouds/projectionSetupMs");
    raster += f.counter("clouds/projectionRasterMs");
    ++i;
  }
  const double n = double(std::max<size_t>(i, 1));
  state.counters["refine_ms"] = refine / n;
  state.counters["mesh_ms"] = mesh / n;
  state.counters["project_ms"] = project / n;
  state.counters["frame_ms"] = frameMs / n;
  state.counters["tets"] = tets / n;
  state.counters["tets_projected"] = projected / n;
  state.counters["fragments"] = fragments / n;
  state.counters["terminated"] = skipped / n;
  state.counters["pt_setup_ms"] = setup / n;
  state.counters["pt_raster_ms"] = raster / n;
  state.counters["full_res_tets"] = 5.0 * 512.0 * 64.0 * 512.0;
  configure(engine, CloudRenderMode::Projected, Cloud{}.lod.accuracy);
}
BENCHMARK(BM_CloudFrame)
    ->ArgNames({"width", "threads", "inside", "exact", "c", "res"})
    ->ArgsProduct({{640, 1280}, {1, 2}, {0, 1}, {0}, {100}, {2}})
    ->Args({640, 2, 0, 1, 100, 2})
    ->Args({640, 2, 1, 1, 100, 2})
    ->ArgsProduct({{640}, {2}, {0, 1}, {0}, {10, 30, 300}, {2}})
    ->ArgsProduct({{640}, {2}, {0, 1}, {0}, {100}, {1, 4}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(16)
    ->UseRealTime();

}  // namespace
}  // namespace nimbus
