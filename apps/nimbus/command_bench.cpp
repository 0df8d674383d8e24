// `nimbus bench`: replay a camera path headless N times and record per-frame,
// per-system times, image digests, the machine and the build (perf/run.h).
// `nimbus compare`: two such runs, per system, with bootstrap intervals.
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>

#include "commands.h"
#include "nimbus/engine/image.h"
#include "nimbus/engine/renderer.h"
#include "nimbus/perf/run.h"
#include "progress.h"
#include "scene_loading.h"

namespace nimbus::app {

namespace fs = std::filesystem;

namespace {

struct BenchOptions {
  std::string scene, path, size = "640x360", out = "out/bench.json";
  int runs = 3, warmup = 1, frames = 24, threads = 0;
  bool quiet = false;
  MediaShadowOptions mediaShadows;
};

int runBench(const BenchOptions& o) {
  int width = 0, height = 0;
  if (!parseSize(o.size, width, height)) {
    std::fprintf(stderr, "nimbus: error: --size: expected WIDTHxHEIGHT (e.g. 640x360), got '%s'\n", o.size.c_str());
    return 2;
  }
  const fs::path out(o.out);
  if (out.extension() != ".json") {
    std::fprintf(stderr, "nimbus: error: --out: expected a .json file, got '%s'\n", o.out.c_str());
    return 2;
  }
  Result<LoadedScene> scene = loadSceneArgument(o.scene);
  if (!scene) return fail(scene.error());
  Engine& engine = *scene->engine;
  if (!o.path.empty())
    if (Status s = applyCameraPath(engine, o.path, o.scene); !s) return fail(s.error());

  RunRecord rec;
  describeMachineAndBuild(rec);
  rec.scene = o.scene.empty() ? "builtin:default" : o.scene;
  rec.sceneDigest = o.scene.rfind("builtin:", 0) == 0 || o.scene.empty() ? "builtin:" + hex64(std::hash<std::string>{}(rec.scene))
                                                                         : fileDigest(o.scene);
  rec.path = o.path.empty() ? "the scene's own" : o.path;
  rec.pathDigest = o.path.empty() || o.path.rfind("builtin:", 0) == 0 ? "builtin:" + hex64(std::hash<std::string>{}(rec.path))
                                                                       : fileDigest(o.path);
  rec.width = width;
  rec.height = height;
  rec.runs = o.runs;
  rec.warmup = o.warmup;
  rec.frames = o.frames;
  const double t0 = engine.pathStart(), t1 = engine.pathEnd();
  std::vector<double> times;
  for (int i = 0; i < o.frames; ++i) times.push_back(o.frames > 1 ? t0 + (t1 - t0) * double(i) / double(o.frames - 1) : t0);
  if (o.frames > 1 && !(t1 > t0))
    std::fprintf(stderr, "nimbus: note: the scene has no camera path, so its %d frames are all at time %g (one frame "
                         "replayed; with a still view, volume actors' T-Buffers keep its pixels); give one with --path\n",
                 o.frames, t0);
  warnPathObstructions(engine, times);

  RenderSettings settings;
  settings.threads = o.threads;
  o.mediaShadows.apply(settings);
  Renderer renderer(settings);
  rec.threads = renderer.threadCount();
  if (!o.quiet)
    std::fprintf(stderr, "nimbus: bench %s along %s: %d warm-up + %d runs of %d frames at %dx%d on %d thread%s\n",
                 scene->label.c_str(), rec.path.c_str(), o.warmup, o.runs, o.frames, width, height, rec.threads,
                 rec.threads == 1 ? "" : "s");
  Progress progress("bench", size_t(o.warmup + o.runs) * times.size());
  size_t done = 0;
  FrameImage image;
  for (int run = -o.warmup; run < o.runs; ++run) {
    if (run >= 0) rec.calibration.push_back(calibrationKernel());
    for (size_t i = 0; i < times.size(); ++i) {
      Profiler profiler;
      const FrameTime ft{uint64_t(i), times[i], i ? times[i] - times[i - 1] : 0.0};
      profiler.beginFrame(ft.frameIndex, ft.seconds);
      const auto start = std::chrono::steady_clock::now();
      engine.update(ft, profiler);
      engine.prepareView(ft, width, height, profiler);
      FrameDescription frame = engine.extract(ft, width, height, profiler);
      Status rendered = renderer.render(frame, image, profiler);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      if (!rendered) return fail(rendered.error());
      profiler.record("frame", ms);
      profiler.endFrame();
      if (run >= 0) {
        RunSample s;
        s.run = run;
        s.frame = int(i);
        s.time = times[i];
        s.digest = imageDigest(image);
        for (const ProfileEntry& e : profiler.lastFrame()->entries)
          if (e.ran) s.ms[e.name] += e.milliseconds;
        rec.samples.push_back(std::move(s));
      }
      char detail[64];
      std::snprintf(detail, sizeof detail, "%s %.1f ms", run < 0 ? "warm-up" : "run", ms);
      if (!o.quiet) progress.update(++done, detail);
    }
  }
  if (!o.quiet) progress.finish();
  std::error_code ec;
  if (out.has_parent_path()) fs::create_directories(out.parent_path(), ec);
  if (Status s = writeText(out, toJson(rec)); !s) return fail(s.error());
  fs::path csv = out;
  csv.replace_extension(".csv");
  if (Status s = writeText(csv, toCsv(rec)); !s) return fail(s.error());
  if (!o.quiet) {
    std::vector<double> frame;
    for (const RunSample& s : rec.samples) frame.push_back(s.ms.at("frame"));
    std::fprintf(stderr, "nimbus: frame median %.1f ms, p95 %.1f ms; wrote %s and %s\n", percentile(frame, 0.5),
                 percentile(frame, 0.95), out.string().c_str(), csv.string().c_str());
  }
  return 0;
}

struct CompareOptionsCli {
  std::string base, fresh, threshold = "5%", plot;
  int resamples = 2000;
};

int runCompare(const CompareOptionsCli& o) {
  std::string t = o.threshold;
  const bool percent = !t.empty() && t.back() == '%';
  if (percent) t.pop_back();
  double threshold = 0.0;
  try {
    size_t used = 0;
    threshold = std::stod(t, &used);
    if (used != t.size() || threshold < 0.0) throw std::invalid_argument("");
  } catch (...) {
    std::fprintf(stderr, "nimbus: error: --threshold: expected a percentage like 5%% or a fraction like 0.05, got '%s'\n",
                 o.threshold.c_str());
    return 2;
  }
  if (percent) threshold /= 100.0;
  Result<RunRecord> base = loadRun(o.base);
  if (!base) return fail(base.error());
  Result<RunRecord> fresh = loadRun(o.fresh);
  if (!fresh) return fail(fresh.error());
  CompareOptions c;
  c.threshold = threshold;
  c.resamples = o.resamples;
  const Comparison cmp = compareRuns(*base, *fresh, c);
  std::printf("%s", formatComparison(cmp, threshold).c_str());
  const fs::path plot = o.plot.empty() ? fs::path(o.fresh).replace_extension(".compare.svg") : fs::path(o.plot);
  if (Status s = writeText(plot, comparisonSvg(*base, *fresh, cmp)); !s) return fail(s.error());
  std::fprintf(stderr, "nimbus: wrote %s\n", plot.string().c_str());
  if (cmp.regression()) {
    std::fprintf(stderr, "nimbus: regression: at least one entry is slower beyond the %.1f%% threshold\n", 100 * threshold);
    return 1;
  }
  return 0;
}

}  // namespace

Command addBenchCommand(CLI::App& app) {
  auto o = std::make_shared<BenchOptions>();
  CLI::App* sub = app.add_subcommand(
      "bench",
      "Replay a camera path headless and record per-frame, per-system wall times (JSON and CSV),\n"
      "with the machine, the build, scene and path digests and an image digest per frame.\n"
      "Deterministic: the same frames every run. Compare two runs with `nimbus compare`.");
  addMemoryLimitOption(sub);
  sub->add_option("scene", o->scene, "scene file or builtin:<name> (default: the built-in default scene)");
  sub->add_option("--path", o->path, "camera path file or builtin:<name> (default: the scene's own path)");
  sub->add_option("--runs", o->runs, "timed replays")->capture_default_str()->check(CLI::Range(1, 1000));
  sub->add_option("--warmup", o->warmup, "untimed replays first (tables, BVHs, caches)")->capture_default_str()->check(
      CLI::Range(0, 100));
  sub->add_option("--frames", o->frames, "frames evenly spaced along the path")->capture_default_str()->check(
      CLI::Range(1, 100000));
  sub->add_option("--size", o->size, "image size WIDTHxHEIGHT")->capture_default_str();
  sub->add_option("--threads", o->threads, "worker threads (0 = all cores)")->capture_default_str()->check(
      CLI::Range(0, 1024));
  sub->add_option("--out", o->out, "the run's JSON file (a CSV goes beside it)")->capture_default_str();
  o->mediaShadows.add(sub);
  sub->add_flag("--quiet,-q", o->quiet, "no progress or summary on stderr");
  return [o] { return runBench(*o); };
}

Command addCompareCommand(CLI::App& app) {
  auto o = std::make_shared<CompareOptionsCli>();
  CLI::App* sub = app.add_subcommand(
      "compare",
      "Compare two `nimbus bench` runs per system and for the whole frame: change of the median and p95\n"
      "with 95% bootstrap intervals (frames paired, runs resampled), a verdict per line, a warning when the\n"
      "pictures differ, and an SVG plot of frame time along the path. Exits with 1 when some line is\n"
      "significantly slower beyond the threshold.");
  sub->add_option("base", o->base, "the reference run (JSON)")->required();
  sub->add_option("new", o->fresh, "the run to judge (JSON)")->required();
  sub->add_option("--threshold", o->threshold, "smallest change that counts, e.g. 5% or 0.05")->capture_default_str();
  sub->add_option("--plot", o->plot, "SVG plot to write (default: beside the new run, .compare.svg)");
  sub->add_option("--resamples", o->resamples, "bootstrap resamples")->capture_default_str()->check(CLI::Range(100, 100000));
  return [o] { return runCompare(*o); };
}

}  // namespace nimbus::app
