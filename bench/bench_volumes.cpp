// Volume actors on the real MRI volume of Debian's mricron-data (ch2.nii.gz,
// 181x217x181) at 512x512: ms per frame (median over an orbit of 8 views)
// per render mode, 1 and 2 threads, samples per second, and the speed-up
// from the accelerations; the derived data's update after an edit. Run:
//   build/bin/nimbus_bench --benchmark_filter=Volume --benchmark_repetitions=3
// Live editing (paper 002): BM_LiveEdit, the temporal-bone phantom. The
// kernels' ceilings on this machine: BM_GatherCeiling, BM_LaneLoadCeiling,
// BM_FmaCeiling.
#include <benchmark/benchmark.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <optional>
#include <random>
#include <thread>

#include <immintrin.h>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/renderer.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/erosion.h"
#include "nimbus/volumes/series_store.h"
#include "nimbus/volumes/trle.h"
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
    resources.gradients(grid, estimator, true, profiler);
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


// Live editing (paper 002, erosion.h): the temporal-bone phantom (256 x 256
// x 128, 8-bit, the paper's size) shaded DVR at 320x240 or 640x480, 2
// threads, median over an orbit of 8 views 10 degrees apart (the paper's
// slices allow 30 degrees off axis), with or without a tool thread
// submitting burrs at 1 kHz. shading: 0 unshaded, 1 precomputed gradient
// volume (a static actor), 2 paper 002 (opacity forward differences, on
// the fly), 3 live central differences.
void BM_LiveEdit(benchmark::State& state) {
  static const std::shared_ptr<const VolumeGrid> bone = makeTemporalBonePhantom();
  const int shading = int(state.range(0)), width = int(state.range(1)), height = width * 3 / 4;
  const bool tool = state.range(2) != 0;
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{vec3(0, 0, 0.16f), quat(1, 0, 0, 0), vec3(1)});
  r.emplace<Camera>(cam, Camera{35.0f, 0.005f, 10.0f});
  r.emplace<Sun>(r.create(), Sun{});
  r.emplace<Sky>(r.create(), Sky{});
  const Entity e = r.create();
  r.emplace<Transform>(e, Transform{vec3(0), quat(1, 0, 0, 0), vec3(1)});
  VolumeActor a;
  a.grid = bone;
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{0.0, vec3(0.0f)}, {60.0, vec3(0.8f, 0.5f, 0.4f)}, {220.0, vec3(1.0f, 0.97f, 0.9f)}, {255.0, vec3(1.0f)}},
      {{0.0, 0.0}, {40.0, 0.0}, {70.0, 0.02}, {150.0, 0.05}, {200.0, 0.6}, {255.0, 0.8}}));
  a.shading = shading != 0;
  if (shading == 2) a.shadingGradient = ShadingGradient::LiveOpacity;
  if (shading == 3) a.shadingGradient = ShadingGradient::LiveCentral;
  if (shading >= 2) makeEditable(a);
  const std::shared_ptr<VolumeEdits> edits = a.edits;
  r.emplace<VolumeActor>(e, a);
  auto enginePtr = createEngine(std::move(r));
  Engine& engine = *enginePtr;
  RenderSettings s;
  s.threads = 2;
  Renderer renderer(s);
  FrameImage image;
  std::vector<double> ms;
  uint64_t samples = 0, burrsShown = 0;
  double seconds = 0.0;
  std::atomic<bool> stop{false};
  std::thread toolThread;
  if (tool && edits)
    toolThread = std::thread([&] {
      const vec3 ext = bone->extent();
      for (int i = 0; !stop; ++i) {
        const float t = float(i % 4000) / 4000.0f;
        edits->submit(Burr{vec3(0.3f * ext.x * std::cos(12.0f * t), 0.3f * ext.y * std::sin(12.0f * t), 0.3f * ext.z),
                           0.0015f, 0.0005f, 0.2f});
        std::this_thread::sleep_for(std::chrono::microseconds(1000));
      }
    });
  auto frame = [&](int i) {
    Transform& camT = engine.registry().get<Transform>(cam);
    const float angle = glm::radians(10.0f * float(i % 8) - 35.0f);
    camT.position = 0.16f * vec3(std::sin(angle), 0.1f, std::cos(angle));
    camT.rotation = lookAtRotation(camT.position, vec3(0));
    Profiler p;
    p.beginFrame(0, 0);
    const auto start = std::chrono::steady_clock::now();
    engine.update(FrameTime{}, p);  // the burrs submitted since the last frame
    engine.prepareView(FrameTime{}, width, height, p);
    FrameDescription f = engine.extract(FrameTime{}, width, height, p);
    (void)renderer.render(f, image, p);
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    p.endFrame();
    for (const auto& m : f.media)
      if (auto* v = dynamic_cast<const VolumeMedium*>(m.get())) samples += v->samplesTaken();
    if (const FrameProfile* fp = p.lastFrame())
      for (const ProfileCounter& c : fp->counters)
        if (c.name == "volumes/editsApplied") burrsShown += uint64_t(c.value);
    return t;
  };
  frame(0);
  samples = 0;
  burrsShown = 0;
  for (auto _ : state)
    for (int i = 0; i < 8; ++i) {
      const double t = frame(i);
      ms.push_back(t * 1e3);
      seconds += t;
    }
  stop = true;
  if (toolThread.joinable()) toolThread.join();
  std::sort(ms.begin(), ms.end());
  state.counters["frame_median_ms"] = ms[ms.size() / 2];
  state.counters["fps"] = 1000.0 / ms[ms.size() / 2];
  state.counters["Msamples_per_s"] = double(samples) * 1e-6 / seconds;
  state.counters["burrs_per_frame"] = double(burrsShown) / double(ms.size());
}
BENCHMARK(BM_LiveEdit)
    ->ArgNames({"shading", "width", "tool"})
    ->Apply([](benchmark::internal::Benchmark* b) {
      for (int width : {320, 640}) {
        for (int shading : {0, 1, 2, 3}) b->Args({shading, width, 0});
        for (int shading : {2, 3}) b->Args({shading, width, 1});
      }
    })
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// A series of n^3 frames for the coherence sweep: a smooth visible field
// (values 70-230 under the benchmarks' transfer function) of which each
// frame gives new values to `fraction` of the voxels: spread, each voxel
// with that probability; localized, the voxels of a box of that volume
// fraction that moves through the volume frame by frame. Values <= 3 are
// the empty class (none here).
std::shared_ptr<const TrleSeries> coherenceSeries(int n, int frames, double fraction, bool spread) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto grid = VolumeGrid::create(glm::ivec3(n), vec3(0.2f / float(n - 1)), VoxelType::UInt8, "coherence").value();
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        grid->at(x, y, z) = float(int(150.0 + 80.0 * std::sin(0.31 * x) * std::cos(0.23 * y) * std::sin(0.17 * z + 0.5)));
  TrleParams p;
  p.emptyUpTo = 3.0f;
  TrleSeries::Builder b(*grid, p);
  const int edge = std::max(1, int(std::lround(double(n) * std::cbrt(fraction))));
  for (int f = 1; f < frames; ++f) {
    const int at = (f * (n - edge)) / std::max(1, frames - 1);  // the moving box's corner
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          const bool change = spread ? u(rng) < fraction
                                     : x >= at && x < at + edge && y >= (n - edge) / 2 && y < (n - edge) / 2 + edge &&
                                           z >= (n - edge) / 2 && z < (n - edge) / 2 + edge;
          if (change) grid->at(x, y, z) = float(70 + int(u(rng) * 160.0));
        }
    (void)b.append(*grid);
  }
  return b.finish();
}

// One animation under a still camera, 2 threads: every frame's time and
// the samples taken. method: 0 every pixel every frame (the brute-force
// baseline), 1-3 the T-Buffer with SL1, SL2, SL3 and the fallback off, 4
// SL3 with the fallback at its default (0.9), 5 batch ("Simul"): SL3 with
// every answer of a pixel made at its first cast.
struct AnimationTimes {
  double first = 0.0, later = 0.0, total = 0.0;
  uint64_t samples = 0, kept = 0, cast = 0, bypassed = 0;
  double timelineMs = 0.0;  // the T-Buffer's preprocess, in the first frame
};
AnimationTimes animate(const std::shared_ptr<const VolumeSeries>& series, int method, bool skipping, int width) {
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{vec3(0.0f, 0.02f, 0.3f), lookAtRotation(vec3(0.0f, 0.02f, 0.3f), vec3(0.0f)), vec3(1)});
  r.emplace<Camera>(cam, Camera{40.0f, 0.01f, 10.0f});
  r.emplace<Sun>(r.create(), Sun{});
  r.emplace<Sky>(r.create(), Sky{});
  VolumeActor a;
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{0.0, vec3(0.0f)}, {60.0, vec3(0.9f, 0.25f, 0.05f)}, {160.0, vec3(1.0f, 0.7f, 0.2f)}, {255.0, vec3(1.0f, 1.0f, 0.85f)}},
      {{0.0, 0.0}, {50.0, 0.0}, {80.0, 0.05}, {200.0, 0.4}, {255.0, 0.8}}));
  a.temporalBuffer = method != 0;
  a.temporalLeaping = method == 1 ? TemporalLeaping::Box : method == 2 ? TemporalLeaping::Intervals : TemporalLeaping::Runtime;
  a.temporalFallback = method == 4 ? 0.9f : 1.0f;
  a.temporalBatch = method == 5;  // paper 003's Simul: SL3, every answer of a pixel made at its first cast
  a.emptySpaceSkipping = skipping;
  playSeries(a, series, 1.0, false);
  const Entity e = r.create();
  r.emplace<Transform>(e, Transform{});
  r.emplace<VolumeActor>(e, a);
  auto engine = createEngine(std::move(r));
  RenderSettings settings;
  settings.threads = 2;
  Renderer renderer(settings);
  FrameImage image;
  AnimationTimes t;
  for (size_t f = 0; f < series->frames(); ++f) {
    const FrameTime ft{f, double(f) + 0.01, 0.0};
    Profiler p;
    p.beginFrame(f, ft.seconds);
    const auto start = std::chrono::steady_clock::now();
    engine->update(ft, p);
    engine->prepareView(ft, width, width, p);
    FrameDescription fd = engine->extract(ft, width, width, p);
    (void)renderer.render(fd, image, p);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    for (const auto& m : fd.media)
      if (auto* v = dynamic_cast<const VolumeMedium*>(m.get())) {
        t.samples += v->samplesTaken();
        if (const auto& b = v->data().temporal) {
          t.kept += b->reused();
          t.cast += b->recast();
          t.bypassed += b->fellBack() ? 1 : 0;
          if (f == 0 && b->timeline()) t.timelineMs = b->timeline()->buildMilliseconds();
        }
      }
    p.endFrame();
    (f == 0 ? t.first : t.later) += ms;
    t.total += ms;
  }
  return t;
}

void reportAnimation(benchmark::State& state, const TrleSeries& s, const AnimationTimes& t) {
  state.counters["first_ms"] = t.first;
  state.counters["pp_ms"] = t.timelineMs;
  state.counters["next_ms"] = s.frames() > 1 ? t.later / double(s.frames() - 1) : 0.0;
  state.counters["total_ms"] = t.total;
  state.counters["Msamples"] = double(t.samples) * 1e-6;
  state.counters["kept_pct"] = t.kept + t.cast > 0 ? 100.0 * double(t.kept) / double(t.kept + t.cast) : 0.0;
  state.counters["bypassed_frames"] = double(t.bypassed);
}

// Time-varying actors (paper 003, Tables 2 and 3's rows): a whole animation
// under a still camera, 400x400. series: 0 Fireball (100^3, 10 frames, the
// paper's), 1 Movingball (128^3, 50 frames), 2 spread noise (96^3, 20
// frames, 30 % of the voxels new every frame: the low-coherence case);
// method as animate(); skipping: the bricks' empty-space skipping (0: the
// paper's setting, where BF-SL1 marches the whole ray). Counters: the
// encoding's build time and size against the raw series, the first frame,
// the mean later frame, the total, the pixels kept.
void BM_TimeVarying(benchmark::State& state) {
  const int which = int(state.range(0)), method = int(state.range(1));
  const bool skipping = state.range(2) != 0;
  static std::shared_ptr<const TrleSeries> series[3];
  static double buildMs[3] = {0.0, 0.0, 0.0};
  if (!series[which]) {
    const auto start = std::chrono::steady_clock::now();
    series[which] = which == 0   ? *makeFireballSeries(100, 10)
                    : which == 1 ? *makeMovingballSeries(128, 50)
                                 : coherenceSeries(96, 20, 0.3, true);
    buildMs[which] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  const TrleSeries& s = *series[which];
  AnimationTimes t;
  for (auto _ : state) t = animate(series[which], method, skipping, 400);
  state.counters["trle_build_ms"] = buildMs[which];
  state.counters["trle_MB"] = double(s.bytesHeld()) / 1048576.0;
  state.counters["raw_MB"] = double(s.rawBytes()) / 1048576.0;
  state.counters["paper_R_occ"] = double(s.paperBytes()) / double(s.rawBytes());
  state.counters["R_coh"] = s.coherence();
  reportAnimation(state, s, t);
}
BENCHMARK(BM_TimeVarying)
    ->ArgNames({"series", "method", "skipping"})
    ->Apply([](benchmark::internal::Benchmark* b) {
      for (int series : {0, 1, 2})
        for (int skipping : {1, 0})
          for (int method : {0, 1, 2, 3, 4, 5}) b->Args({series, method, skipping});
    })
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// Paper 003's Table 3 on the built-in time-varying scenes, 320x240, every
// frame of their series under their still camera: scene 0 Multiball
// (Fireball and a turned Movingball overlapping), 1 the real-data case
// (Colin27, its head keeping a still-view buffer, with a growing lesion on
// its own grid). method: 0 every pixel every frame (and no still-view
// buffer), 1-3 SL1, SL2, SL3 (fallback off), 5 batch (Simul).
void BM_TimeVaryingScene(benchmark::State& state) {
  const int which = int(state.range(0)), method = int(state.range(1));
  AnimationTimes t;
  size_t frames = 0;
  for (auto _ : state) {
    Result<Registry> made = makeBuiltinScene(which == 0 ? "multiball" : "multimodal");
    if (!made) {
      state.SkipWithError(made.error().format().c_str());
      return;
    }
    Registry r = std::move(*made);
    double fps = 1.0;
    r.view<VolumeActor>().each([&](Entity, VolumeActor& a) {
      a.temporalBuffer = method != 0;
      if (method == 0) a.stillViewBuffer = false;
      a.temporalLeaping = method == 1 ? TemporalLeaping::Box : method == 2 ? TemporalLeaping::Intervals : TemporalLeaping::Runtime;
      a.temporalFallback = 1.0f;
      a.temporalBatch = method == 5;
      if (a.series) fps = a.series->framesPerSecond(), frames = std::max(frames, a.series->series()->frames());
    });
    auto engine = createEngine(std::move(r));
    RenderSettings settings;
    settings.threads = 2;
    Renderer renderer(settings);
    FrameImage image;
    t = AnimationTimes{};
    for (size_t f = 0; f < frames; ++f) {
      const FrameTime ft{f, (double(f) + 0.01) / fps, 0.0};
      Profiler p;
      p.beginFrame(f, ft.seconds);
      const auto start = std::chrono::steady_clock::now();
      engine->update(ft, p);
      engine->prepareView(ft, 320, 240, p);
      FrameDescription fd = engine->extract(ft, 320, 240, p);
      (void)renderer.render(fd, image, p);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      for (const auto& m : fd.media)
        if (auto* v = dynamic_cast<const VolumeMedium*>(m.get()))
          if (const auto& b = v->data().temporal) t.kept += b->reused(), t.cast += b->recast();
      p.endFrame();
      (f == 0 ? t.first : t.later) += ms;
      t.total += ms;
    }
  }
  state.counters["frames"] = double(frames);
  state.counters["first_ms"] = t.first;
  state.counters["next_ms"] = frames > 1 ? t.later / double(frames - 1) : 0.0;
  state.counters["total_ms"] = t.total;
  state.counters["kept_pct"] = t.kept + t.cast > 0 ? 100.0 * double(t.kept) / double(t.kept + t.cast) : 0.0;
}
BENCHMARK(BM_TimeVaryingScene)
    ->ArgNames({"scene", "method"})
    ->ArgsProduct({{0, 1}, {0, 1, 2, 3, 5}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// Out-of-core series (series_store.h, paper 003 Sec. 6): the animation of
// BM_TimeVarying played from memory (storage 0) or streamed from a store
// (1: a budget that holds the whole store, 2: 256 KiB, so every frame reads
// its changes from the file again; the files are in the OS's page cache,
// so this measures the streaming's own cost, not the disk's). method as
// animate() (0 cast every pixel, 3 the T-Buffer with SL3). Counters: the
// store's write time and size, what the animation read, the frames.
void BM_OutOfCore(benchmark::State& state) {
  const int which = int(state.range(0)), storage = int(state.range(1)), method = int(state.range(2));
  const std::string name = which == 0 ? "fireball" : "movingball";
  const int n = which == 0 ? 100 : 128, frames = which == 0 ? 10 : 50;
  const std::filesystem::path folder =
      std::filesystem::temp_directory_path() / ("nimbus-bench-store-" + name + "-" + std::to_string(::getpid()));
  double writeMs = 0.0;
  std::shared_ptr<const VolumeSeries> series;
  std::optional<SeriesStoreParams> store;
  if (storage > 0) {
    store.emplace();
    store->folder = folder;
    store->memoryBudget = storage == 1 ? uint64_t(1) << 30 : uint64_t(256) << 10;
    store->blockBytes = uint64_t(1) << 20;
  }
  const auto start = std::chrono::steady_clock::now();
  SeriesEncoder encoder(store);
  if (Status made = encodeSeriesPhantom(name, n, frames, encoder); !made) {
    state.SkipWithError(made.error().format().c_str());
    return;
  }
  series = *encoder.finish();
  writeMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  AnimationTimes t;
  for (auto _ : state) t = animate(series, method, true, 400);
  if (const auto* s = dynamic_cast<const StreamedSeries*>(series.get())) {
    const SeriesStoreStats st = s->stats();
    state.counters["store_write_ms"] = writeMs;
    state.counters["disk_MB"] = double(s->diskBytes()) / 1048576.0;
    state.counters["read_MB"] = double(st.bytesRead) / 1048576.0;
    state.counters["held_MB"] = double(s->bytesHeld()) / 1048576.0;
    state.counters["blocks"] = double(s->blocks());
    state.counters["skipped_steps"] = double(st.blocksSkipped);
  } else {
    state.counters["trle_build_ms"] = writeMs;
    state.counters["held_MB"] = double(series->bytesHeld()) / 1048576.0;
  }
  state.counters["first_ms"] = t.first;
  state.counters["next_ms"] = series->frames() > 1 ? t.later / double(series->frames() - 1) : 0.0;
  state.counters["total_ms"] = t.total;
  series.reset();
  std::filesystem::remove_all(folder);
}
BENCHMARK(BM_OutOfCore)
    ->ArgNames({"series", "storage", "method"})
    ->Apply([](benchmark::internal::Benchmark* b) {
      for (int series : {0, 1})
        for (int method : {0, 3})
          for (int storage : {0, 1, 2}) b->Args({series, storage, method});
    })
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

// Paper 003's digest, test 6: the speed-up against the fraction of voxels
// that change per frame, localized (a moving box) or spread (random
// voxels). 64^3, 12 frames, 320x320. permille: voxels changed per
// thousand; method as animate() (0, 3 and 4). The ratio to method 0 at
// the same fraction is the speed-up's inverse; scripts/plot-coherence.py
// draws docs/benchmarks/coherence.svg from the JSON output.
void BM_TimeVaryingCoherence(benchmark::State& state) {
  const double fraction = double(state.range(0)) / 1000.0;
  const bool spread = state.range(1) != 0;
  const int method = int(state.range(2));
  const auto series = coherenceSeries(64, 12, fraction, spread);
  AnimationTimes t;
  for (auto _ : state) t = animate(series, method, true, 320);
  state.counters["R_coh"] = series->coherence();
  reportAnimation(state, *series, t);
}
BENCHMARK(BM_TimeVaryingCoherence)
    ->ArgNames({"permille", "spread", "method"})
    ->Apply([](benchmark::internal::Benchmark* b) {
      for (int spread : {0, 1})
        for (int permille : {1, 10, 30, 100, 300, 1000})
          for (int method : {0, 3, 4}) b->Args({permille, spread, method});
    })
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// The machine's ceilings for the volume kernels' roofline (issue 18), on
// one core: 8 floats at a time from a table that fits in L1 (16 KB) or L2
// (512 KB), 8 independent loads in flight, read by `load8(table, indices)`;
// and 8-wide FMAs, 8 independent chains. Counters: elements (lanes) per
// second.
template <class Load8>
void loadCeiling(benchmark::State& state, Load8 load8) {
  const int bytes = int(state.range(0));
  std::vector<float> table(size_t(bytes) / sizeof(float));
  for (size_t i = 0; i < table.size(); ++i) table[i] = float(i & 255);
  const int mask = int(table.size()) - 1;
  std::mt19937 rng(7);
  alignas(32) int32_t start[64];
  for (int& s : start) s = int(rng()) & mask;
  __m256i idx[8];
  for (int k = 0; k < 8; ++k) idx[k] = _mm256_load_si256(reinterpret_cast<const __m256i*>(start + 8 * k));
  const __m256i m = _mm256_set1_epi32(mask), step = _mm256_set1_epi32(977);
  __m256 acc[8];
  for (__m256& a : acc) a = _mm256_setzero_ps();
  int64_t loads = 0;
  for (auto _ : state) {
    for (int r = 0; r < 1024; ++r)
      for (int k = 0; k < 8; ++k) {
        acc[k] = _mm256_add_ps(acc[k], load8(table.data(), idx[k]));
        idx[k] = _mm256_and_si256(_mm256_add_epi32(idx[k], step), m);
      }
    loads += 8 * 1024;
  }
  float sink = 0.0f;
  for (const __m256& a : acc) sink += _mm256_cvtss_f32(a);
  benchmark::DoNotOptimize(sink);
  state.counters["elements/s"] = benchmark::Counter(double(loads) * 8.0, benchmark::Counter::kIsRate);
}

// AVX2 gathers.
void BM_GatherCeiling(benchmark::State& state) {
  loadCeiling(state, [](const float* t, __m256i ix) { return _mm256_i32gather_ps(t, ix, 4); });
}
BENCHMARK(BM_GatherCeiling)->Arg(16 << 10)->Arg(512 << 10)->Unit(benchmark::kMicrosecond);

// The same loads, each lane's float read by a scalar load and inserted
// (how the DVR and MIP kernels read the compact copy, simd::loadRows).
// On this project's AMD Zen 5 machines the two reach the same rate here,
// with the indices computed in registers; with indices read from memory
// the lane loads reached 1.4x the gather's rate, and the volume kernels
// ran 4-5 % faster with them (issue 18).
void BM_LaneLoadCeiling(benchmark::State& state) {
  loadCeiling(state, [](const float* t, __m256i ix) {
    alignas(32) int32_t at[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(at), ix);
    __m128 lo = _mm_load_ss(t + at[0]), hi = _mm_load_ss(t + at[4]);
    lo = _mm_insert_ps(lo, _mm_load_ss(t + at[1]), 0x10), hi = _mm_insert_ps(hi, _mm_load_ss(t + at[5]), 0x10);
    lo = _mm_insert_ps(lo, _mm_load_ss(t + at[2]), 0x20), hi = _mm_insert_ps(hi, _mm_load_ss(t + at[6]), 0x20);
    lo = _mm_insert_ps(lo, _mm_load_ss(t + at[3]), 0x30), hi = _mm_insert_ps(hi, _mm_load_ss(t + at[7]), 0x30);
    return _mm256_set_m128(hi, lo);
  });
}
BENCHMARK(BM_LaneLoadCeiling)->Arg(16 << 10)->Arg(512 << 10)->Unit(benchmark::kMicrosecond);

void BM_FmaCeiling(benchmark::State& state) {
  __m256 acc[8];
  for (int k = 0; k < 8; ++k) acc[k] = _mm256_set1_ps(float(k));
  const __m256 a = _mm256_set1_ps(0.999f), b = _mm256_set1_ps(0.001f);
  int64_t fmas = 0;
  for (auto _ : state) {
    for (int r = 0; r < 1024; ++r)
      for (__m256& x : acc) x = _mm256_fmadd_ps(x, a, b);
    fmas += 8 * 1024;
  }
  float sink = 0.0f;
  for (const __m256& x : acc) sink += _mm256_cvtss_f32(x);
  benchmark::DoNotOptimize(sink);
  state.counters["flops/s"] = benchmark::Counter(double(fmas) * 16.0, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FmaCeiling)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace nimbus
