// Volume actors on the real MRI volume of Debian's mricron-data (ch2.nii.gz,
// 181x217x181) at 512x512: ms per frame (median over an orbit of 8 views)
// per render mode, 1 and 2 threads, samples per second, and the speed-up
// from the accelerations; the derived data's update after an edit. Run:
//   build/bin/nimbus_bench --benchmark_filter=Volume --benchmark_repetitions=3
#include <benchmark/benchmark.h>

#include <chrono>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/renderer.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_medium.h"

namespace nimbus {
namespace {

std::shared_ptr<const VolumeGrid> colin() {
  static std::shared_ptr<const VolumeGrid> grid = [] {
    auto g = loadVolume(mricronTemplate("ch2.nii.gz"));
    return g.ok() ? std::shared_ptr<const VolumeGrid>(*g) : nullptr;
  }();
  return grid;
}

enum Mode { kDvr, kShaded, kMip, kIso, kBubble, kMixed, kLmip, kShearWarp, kIsoVisible, kPost };

Registry headScene(Mode mode, bool accelerate) {
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{vec3(0, 0, 0.42f), quat(1, 0, 0, 0), vec3(1)});
  r.emplace<Camera>(cam, Camera{35.0f, 0.01f, 10.0f});
  r.emplace<Sun>(r.create(), Sun{});
  r.emplace<Sky>(r.create(), Sky{});
  const Entity head = r.create();
  r.emplace<Transform>(head, Transform{vec3(0), glm::angleAxis(glm::radians(-90.0f), vec3(1, 0, 0)), vec3(1)});
  VolumeActor a;
  a.grid = colin();
  const auto g = a.grid;
  a.transferFunction = std::make_shared<TransferFunction>(
      transferFunctionPreset("mri-head")->rescaled(0, 1, g->minValue(), g->maxValue()));
  a.emptySpaceSkipping = accelerate;
  if (!accelerate) a.terminationTransmittance = 0.0f;
  const float mid = 0.45f * g->maxValue();
  switch (mode) {
    case kDvr: break;
    case kShaded: a.shading = true; break;
    case kMip: a.mode = VolumeRenderMode::Mip; break;
    case kLmip: a.mode = VolumeRenderMode::Lmip; a.lmipThreshold = mid; break;
    case kIso: a.mode = VolumeRenderMode::Isosurface; a.isosurfaces = {{mid, vec3(0.9f, 0.8f, 0.7f), 1.0f}}; break;
    case kMixed: a.mode = VolumeRenderMode::Mixed; a.isosurfaces = {{mid, vec3(0.9f, 0.8f, 0.7f), 1.0f}}; break;
    case kBubble: a.mode = VolumeRenderMode::Bubble; a.isosurfaces = {{0.7f * g->maxValue(), vec3(0.9f), 1.0f}}; break;
    case kShearWarp: a.mode = VolumeRenderMode::ShearWarp; break;
    case kIsoVisible: a.mode = VolumeRenderMode::IsoVisible; a.isosurfaces = {{mid, vec3(0.9f), 1.0f}}; break;
    case kPost: a.classification = Classification::PostClassified; break;
  }
  r.emplace<VolumeActor>(head, a);
  return r;
}

// args: mode, threads, accelerate
void BM_VolumeColin(benchmark::State& state) {
  if (!colin()) {
    state.SkipWithError("mricron-data is not installed");
    return;
  }
  auto enginePtr = createEngine(headScene(Mode(state.range(0)), state.range(2) != 0));
  Engine& engine = *enginePtr;
  RenderSettings s;
  s.threads = int(state.range(1));
  Renderer renderer(s);
  FrameImage image;
  std::vector<double> ms;
  uint64_t samples = 0;
  double seconds = 0.0;
  auto frame = [&](int i) {
    Transform& cam = engine.registry().get<Transform>(engine.registry().view<Camera>().front());
    const float a = glm::radians(45.0f * float(i));
    cam.position = 0.42f * vec3(std::sin(a), 0.15f, std::cos(a));
    cam.rotation = lookAtRotation(cam.position, vec3(0));
    Profiler p;
    p.beginFrame(0, 0);
    engine.prepareView(FrameTime{}, 512, 512, p);
    FrameDescription f = engine.extract(FrameTime{}, 512, 512, p);
    const auto start = std::chrono::steady_clock::now();
    (void)renderer.render(f, image, p);
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    p.endFrame();
    for (const auto& m : f.media)
      if (auto* v = dynamic_cast<const VolumeMedium*>(m.get())) samples += v->samplesTaken();
    return t;
  };
  frame(0);  // derived data built before timing
  samples = 0;
  for (auto _ : state) {
    for (int i = 0; i < 8; ++i) {
      const double t = frame(i);
      ms.push_back(t * 1e3);
      seconds += t;
    }
  }
  std::sort(ms.begin(), ms.end());
  state.counters["frame_median_ms"] = ms[ms.size() / 2];
  state.counters["fps"] = 1000.0 / ms[ms.size() / 2];
  state.counters["Msamples_per_s"] = double(samples) * 1e-6 / seconds;
}
BENCHMARK(BM_VolumeColin)
    ->ArgNames({"mode", "threads", "accel"})
    ->Apply([](benchmark::internal::Benchmark* b) {
      for (int mode : {kDvr, kShaded, kPost, kMip, kLmip, kIso, kMixed, kBubble, kShearWarp, kIsoVisible})
        for (int threads : {1, 2}) b->Args({mode, threads, 1});
      // The same without accelerations (empty-space skipping, early termination, fast MIP, masks).
      for (int mode : {kDvr, kShaded, kMip, kIso}) b->Args({mode, 2, 0});
    })
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// Derived data after an edit of the head (the live-edit case): the
// gradients (central, regression 3^3, 5^3), min/max bricks and empty-brick
// flags updated for a cube of `edge` voxels written (changed(box)), or
// rebuilt (edge 0: changed() without a box). ms per edit; the update also
// copies the older version's data (a frame in flight may read it).
void BM_VolumeEditDerivedData(benchmark::State& state) {
  if (!colin()) {
    state.SkipWithError("mricron-data is not installed");
    return;
  }
  const auto estimator = GradientEstimator(state.range(0));
  const int edge = int(state.range(1));
  auto grid = std::make_shared<VolumeGrid>(*colin());
  const TransferFunction tf = transferFunctionPreset("mri-head")->rescaled(0, 1, grid->minValue(), grid->maxValue());
  PreintegrationParams p;
  p.valueMin = grid->minValue();
  p.valueMax = grid->maxValue();
  VolumeResources resources;
  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  const auto table = resources.table(tf, p, 0.5, profiler);
  auto derive = [&] {
    resources.gradients(grid, estimator, profiler);
    resources.emptyBricks(grid, tf, table, profiler);
  };
  derive();
  const glm::ivec3 centre = grid->dims() / 2;
  float value = 0.0f;
  for (auto _ : state) {
    const GridBox box{centre - edge / 2, centre - edge / 2 + glm::max(edge, 1) - 1};
    value = value == 0.0f ? grid->maxValue() : 0.0f;
    for (int z = box.lo.z; z <= box.hi.z; ++z)
      for (int y = box.lo.y; y <= box.hi.y; ++y)
        for (int x = box.lo.x; x <= box.hi.x; ++x) grid->at(x, y, z) = value;
    if (edge > 0)
      grid->changed(box);
    else
      grid->changed();
    const auto start = std::chrono::steady_clock::now();
    derive();
    state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    resources.beginFrame();
    profiler.endFrame();
    profiler.clear();
    profiler.beginFrame(0, 0.0);
  }
}
BENCHMARK(BM_VolumeEditDerivedData)
    ->ArgNames({"estimator", "edge"})
    ->ArgsProduct({{0, 1, 2}, {0, 4, 16, 64}})
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(5);

}  // namespace
}  // namespace nimbus
