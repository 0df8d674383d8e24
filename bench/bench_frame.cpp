// Frame benchmarks on the built-in default scene:
// - primary-ray throughput at 1280x720 (packets vs single rays, 1 and 2
//   threads), with the split between Embree traversal and shading;
// - frame time over the default camera path at 640x360 and 1280x720
//   (median and p95 over the path's frames).
// Run: build/bin/nimbus_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/renderer.h"

namespace nimbus {
namespace {

struct FrameRun {
  double renderMs = 0, traceMs = 0, shadeMs = 0, mediaMs = 0;
  double primary = 0, shadow = 0;
};

FrameRun renderOnce(Engine& engine, Renderer& renderer, int w, int h, double time, FrameImage& image) {
  Profiler p;
  p.beginFrame(0, time);
  const FrameTime ft{0, time, 0.0};
  engine.update(ft, p);
  engine.prepareView(ft, w, h, p);
  FrameDescription frame = engine.extract(ft, w, h, p);
  (void)renderer.render(frame, image, p);
  p.endFrame();
  const FrameProfile& f = *p.lastFrame();
  FrameRun r;
  r.renderMs = f.find("render")->milliseconds;
  r.traceMs = f.find("render/surfaces/trace")->milliseconds;
  r.shadeMs = f.find("render/surfaces/shade")->milliseconds;
  for (const ProfileEntry& e : f.entries)
    if (e.name.rfind("render/media/", 0) == 0 || e.name == "render/composite") r.mediaMs += e.milliseconds;
  r.primary = f.counter("rays/primary");
  r.shadow = f.counter("rays/shadow");
  return r;
}

// args: threads, packet (1) or single (0), shadows
void BM_PrimaryRays(benchmark::State& state) {
  auto enginePtr = createEngine(makeDefaultScene());
  Engine& engine = *enginePtr;
  RenderSettings s;
  s.threads = int(state.range(0));
  s.rayMode = state.range(1) ? RayMode::Packet : RayMode::Single;
  s.shadows = state.range(2) != 0;
  Renderer renderer(s);
  FrameImage image;
  renderOnce(engine, renderer, 1280, 720, 4.0, image);  // build BVHs outside the timing
  FrameRun sum;
  for (auto _ : state) {
    const FrameRun r = renderOnce(engine, renderer, 1280, 720, 4.0, image);
    sum.traceMs += r.traceMs;
    sum.shadeMs += r.shadeMs;
    sum.mediaMs += r.mediaMs;
    sum.primary += r.primary;
    sum.shadow += r.shadow;
    benchmark::DoNotOptimize(image.color.data());
  }
  const double n = double(state.iterations());
  state.counters["primary_Mrays_per_s"] = benchmark::Counter(sum.primary * 1e-6, benchmark::Counter::kIsRate);
  state.counters["all_Mrays_per_s"] =
      benchmark::Counter((sum.primary + sum.shadow) * 1e-6, benchmark::Counter::kIsRate);
  // Thread time per frame (summed over workers), and the traversal share of the surface pass.
  state.counters["trace_cpu_ms"] = sum.traceMs / n;
  state.counters["shade_cpu_ms"] = sum.shadeMs / n;
  state.counters["media_cpu_ms"] = sum.mediaMs / n;
  state.counters["trace_share"] = sum.traceMs / (sum.traceMs + sum.shadeMs);
}
BENCHMARK(BM_PrimaryRays)
    ->ArgNames({"threads", "packet", "shadows"})
    ->Args({1, 1, 1})
    ->Args({2, 1, 1})
    ->Args({1, 0, 1})
    ->Args({2, 0, 1})
    ->Args({2, 1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// args: width, height, threads. One iteration renders the whole path (24 frames).
void BM_DefaultScenePath(benchmark::State& state) {
  const int w = int(state.range(0)), h = int(state.range(1));
  auto enginePtr = createEngine(makeDefaultScene());
  Engine& engine = *enginePtr;
  RenderSettings s;
  s.threads = int(state.range(2));
  Renderer renderer(s);
  FrameImage image;
  constexpr int kFrames = 24;
  const double t0 = engine.pathStart(), t1 = engine.pathEnd();
  renderOnce(engine, renderer, w, h, t0, image);
  std::vector<double> frameMs;
  for (auto _ : state) {
    for (int i = 0; i < kFrames; ++i) {
      const auto start = std::chrono::steady_clock::now();
      renderOnce(engine, renderer, w, h, t0 + (t1 - t0) * i / (kFrames - 1), image);
      frameMs.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    }
  }
  std::sort(frameMs.begin(), frameMs.end());
  state.counters["frame_median_ms"] = frameMs[frameMs.size() / 2];
  state.counters["frame_p95_ms"] = frameMs[std::min(frameMs.size() - 1, size_t(0.95 * double(frameMs.size())))];
  state.counters["fps_median"] = 1000.0 / frameMs[frameMs.size() / 2];
}
BENCHMARK(BM_DefaultScenePath)
    ->ArgNames({"w", "h", "threads"})
    ->Args({640, 360, 1})
    ->Args({640, 360, 2})
    ->Args({1280, 720, 1})
    ->Args({1280, 720, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace nimbus


