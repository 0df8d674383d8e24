#include <filesystem>
#include <fstream>
#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <set>
#include <thread>

#include "accuracy_support.h"
#include "commands.h"
#include <nlohmann/json.hpp>

#include "nimbus/content/knobs.h"
#include "nimbus/engine/atomic_file.h"
#include "nimbus/engine/hash.h"
#include "nimbus/engine/image.h"
#include "nimbus/engine/json_reader.h"
#include "nimbus/perf/accuracy.h"
#include "nimbus/perf/run.h"
#include "nimbus/engine/log.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/engine/renderer.h"
#include "frame_selection.h"
#include "mpi_support.h"
#include "progress.h"
#include "scene_loading.h"
#include "video.h"

namespace nimbus::app {

namespace fs = std::filesystem;


namespace {

struct RenderOptions {
  std::string scene;
  std::string path;
  int frames = 0;
  double time = 0.0;
  bool timeGiven = false;
  std::string size = "1280x720";
  std::string out;
  int threads = 0;
  int tile = 32;
  std::string rays = "packet";
  bool noShadows = false;
  MediaShadowOptions mediaShadows;
  bool exr = false;
  float exposure = 1.0f;
  bool stats = false;
  bool quiet = false;
  double maxError = -1.0;  // < 0: not given
  std::string accuracyReport = "out/accuracy/accuracy.json";
  bool noVerify = false;
  int verifyFrames = 3;
  bool reference = false;
  std::string video;
  double fps = 0.0;  // 0: from the path
  int spp = 1;
  std::string frameRange, shard;  // frame_selection.h
  bool resume = false;
  std::string schedule = "static";  // under mpirun (mpi_support.h)
};

// What a frame's picture depends on besides its index: the scene and path
// (their bytes, for files), the options that change pixels, the build. A
// frame recorded under another identity is never kept by --resume.
std::string runIdentity(const RenderOptions& o, size_t frames) {
  RunRecord build;
  describeMachineAndBuild(build);
  const bool sceneFile = !o.scene.empty() && o.scene.rfind("builtin:", 0) != 0;
  const bool pathFile = !o.path.empty() && o.path.rfind("builtin:", 0) != 0;
  const nlohmann::json j = {{"scene", o.scene.empty() ? "builtin:default" : o.scene},
                            {"sceneDigest", sceneFile ? fileDigest(o.scene) : ""},
                            {"path", o.path},
                            {"pathDigest", pathFile ? fileDigest(o.path) : ""},
                            {"size", o.size},
                            {"frames", frames},
                            {"fps", o.fps},
                            {"exposure", o.exposure},
                            {"spp", o.spp},
                            {"rays", o.rays},
                            {"shadows", !o.noShadows},
                            {"mediaShadows", {o.mediaShadows.mode, o.mediaShadows.mapResolution, o.mediaShadows.lightShafts,
                                              o.mediaShadows.lightShaftMap}},
                            {"maxError", o.maxError},
                            {"reference", o.reference},
                            {"revision", build.revision}};
  Hasher h;
  for (const char c : j.dump()) h.add(c);
  return hex64(h.value);
}

// --max-error: the fastest configuration on the report's front whose
// measured error is within the bound, applied to the scene, then verified:
// it and the reference render a sample of this render's frames at the
// report's size, and when the measured RMSE exceeds the bound the next
// (slower, finer) front point is tried. Returns the resolution scale.
Result<float> chooseSettings(const RenderOptions& o, Engine& engine, RenderSettings& settings,
                             const std::vector<double>& times) {
  std::error_code ec;
  if (!fs::exists(o.accuracyReport, ec))
    return Error(o.accuracyReport, "", "no such file (make the report with `nimbus accuracy`)");
  Result<std::string> text = readTextFile(o.accuracyReport);
  if (!text) return text.error();
  Result<AccuracyReport> report = parseAccuracyReport(*text, o.accuracyReport);
  if (!report) return report.error();
  // What the report measured, against what is rendered now.
  const std::string scene = o.scene.empty() ? "builtin:default" : o.scene;
  const std::string path = o.path.empty() ? "the scene's own" : o.path;
  if (report->scene != scene)
    std::fprintf(stderr, "nimbus: warning: the accuracy report was measured on %s, not %s\n", report->scene.c_str(),
                 scene.c_str());
  if (report->path != path)
    std::fprintf(stderr, "nimbus: warning: the accuracy report was measured on the path %s, not %s\n",
                 report->path.c_str(), path.c_str());
  int width = 0, height = 0;
  parseSize(o.size, width, height);
  if (report->width != width || report->height != height)
    std::fprintf(stderr,
                 "nimbus: warning: the accuracy report was measured at %dx%d, this render is %dx%d (errors depend on "
                 "the size; the bound is verified at %dx%d)\n",
                 report->width, report->height, width, height, report->width, report->height);
  using Measured = AccuracyReport::Configuration;
  std::vector<const Measured*> candidates;  // front points, fastest first
  double bestError = INFINITY;
  for (const Measured& c : report->configurations) {
    bestError = std::min(bestError, c.rmse);
    if (c.front) candidates.push_back(&c);
  }
  // Only those the report measured within the bound, fastest first.
  std::erase_if(candidates, [&](const Measured* c) { return c->rmse > o.maxError; });
  std::sort(candidates.begin(), candidates.end(), [](const Measured* a, const Measured* b) { return a->ms < b->ms; });
  if (candidates.empty()) {
    char m[200];
    std::snprintf(m, sizeof m, "no measured configuration has RMSE <= %g (the most accurate has %g)", o.maxError, bestError);
    return Error(o.accuracyReport, "", m);
  }
  const std::vector<Knob> knobs = sceneKnobs(engine.registry());
  auto apply = [&](const Measured& c, RenderConfig& config) -> Status {
    config.settings = settings;
    for (const auto& [name, value] : c.values) {
      const auto k = std::find_if(knobs.begin(), knobs.end(), [&](const Knob& x) { return x.name == name; });
      if (k == knobs.end()) return Error(o.accuracyReport, "", "the report sets '" + name + "', which this scene does not have");
      k->apply(engine.registry(), config, value);
    }
    return Ok{};
  };
  if (o.noVerify) {
    RenderConfig config;
    if (Status s = apply(*candidates.front(), config); !s) return s.error();
    settings = config.settings;
    std::fprintf(stderr, "nimbus: --max-error %g: chose '%s' (measured RMSE %.3g, %.1f ms per frame at %dx%d; not verified)\n",
                 o.maxError, candidates.front()->label.c_str(), candidates.front()->rmse, candidates.front()->ms,
                 report->width, report->height);
    return config.resolutionScale;
  }
  // The sample: up to --verify-frames of this render's frames, spread evenly.
  std::vector<double> sample;
  const size_t n = std::min(times.size(), size_t(std::max(1, o.verifyFrames)));
  for (size_t i = 0; i < n; ++i) sample.push_back(times[n == 1 ? 0 : i * (times.size() - 1) / (n - 1)]);
  Result<LoadedScene> truth = loadSceneArgument(o.scene);
  if (!truth) return truth.error();
  if (!o.path.empty())
    if (Status s = applyCameraPath(*truth->engine, o.path, o.scene); !s) return s.error();
  RenderConfig refConfig;
  refConfig.settings = settings;
  applyReference(truth->engine->registry(), refConfig);
  std::vector<FrameImage> refs, images;
  Status status = Ok{};
  const int vw = report->width, vh = report->height;
  std::fprintf(stderr, "nimbus: --max-error %g: verifying on %zu frame%s at %dx%d against the reference\n", o.maxError,
               sample.size(), sample.size() == 1 ? "" : "s", vw, vh);
  renderFrames(*truth->engine, refConfig, sample, vw, vh, 0, refs, status);
  if (!status) return status.error();
  for (const Measured* c : candidates) {
    RenderConfig config;
    if (Status s = apply(*c, config); !s) return s.error();
    renderFrames(engine, config, sample, vw, vh, 0, images, status);
    if (!status) return status.error();
    const double measured = aggregate(images, refs).rmse;
    if (measured <= o.maxError) {
      settings = config.settings;
      std::fprintf(stderr,
                   "nimbus: --max-error %g: chose '%s' (report: RMSE %.3g, %.1f ms per frame; verified on this "
                   "render's frames: RMSE %.3g)\n",
                   o.maxError, c->label.c_str(), c->rmse, c->ms, measured);
      return config.resolutionScale;
    }
    std::fprintf(stderr, "nimbus: --max-error %g: '%s' measures RMSE %.3g on this render's frames (report: %.3g); trying a finer one\n",
                 o.maxError, c->label.c_str(), measured, c->rmse);
  }
  char m[240];
  std::snprintf(m, sizeof m,
                "no configuration on the report's front keeps RMSE <= %g on this render's frames; raise --max-error, "
                "measure a report on this path (`nimbus accuracy --path`), or render the truth with --reference",
                o.maxError);
  return Error(o.accuracyReport, "", m);
}

bool hasImageExtension(const fs::path& p) {
  const std::string e = p.extension().string();
  return e == ".png" || e == ".exr" || e == ".PNG" || e == ".EXR";
}

int runRender(const RenderOptions& o, const Ranks& ranks) {
  int width = 0, height = 0;
  if (!parseSize(o.size, width, height)) {
    std::fprintf(stderr, "nimbus: error: --size: expected WIDTHxHEIGHT (e.g. 1280x720), got '%s'\n", o.size.c_str());
    return 2;
  }
  Result<LoadedScene> scene = loadSceneArgument(o.scene);
  if (!scene) return fail(scene.error());
  Engine& engine = *scene->engine;
  if (!o.path.empty()) {
    Status s = applyCameraPath(engine, o.path, o.scene);
    if (!s) return fail(s.error());
  }

  // Scene times to render.
  std::vector<double> times;
  const double t0 = engine.pathStart(), t1 = engine.pathEnd();
  if (o.timeGiven) {
    times.push_back(o.time);
  } else if (o.frames > 1 && !(t1 > t0) && o.fps > 0.0) {
    // No camera path to span (a still camera over playing series): --fps spaces the frames.
    for (int i = 0; i < o.frames; ++i) times.push_back(t0 + double(i) / o.fps);
  } else if (o.frames > 1) {
    if (!(t1 > t0))
      std::fprintf(stderr, "nimbus: note: the scene has no camera path, so its %d frames are all at time %g; "
                           "--fps F spaces them 1/F s apart\n", o.frames, t0);
    for (int i = 0; i < o.frames; ++i) times.push_back(t0 + (t1 - t0) * double(i) / double(o.frames - 1));
  } else {
    times.push_back(t0);
  }
  const bool multi = times.size() > 1;
  Result<FrameSelection> selection = parseFrameSelection(o.frameRange, o.shard);
  if (!selection) {
    std::fprintf(stderr, "nimbus: error: %s\n", selection.error().format().c_str());
    return kExitUsage;
  }
  if ((!selection->whole() || o.resume) && !multi) {
    std::fprintf(stderr, "nimbus: error: --frame-range, --shard and --resume work on a render of several frames (--frames N)\n");
    return kExitUsage;
  }
  if (!selection->whole() && !o.video.empty()) {
    std::fprintf(stderr, "nimbus: error: --video needs every frame of the run: encode the frames after the parts are done\n");
    return kExitUsage;
  }
  if (ranks.size > 1 && (!o.shard.empty() || !multi || !o.video.empty())) {
    std::fprintf(stderr, "nimbus: error: under mpirun the ranks share the frames of one multi-frame render (--frames N): "
                         "no --shard (each array task may be an MPI job with --frame-range) and no --video\n");
    return kExitUsage;
  }
  const std::vector<size_t> selected = selection->indices(times.size());
  if (selected.empty()) {
    std::fprintf(stderr, "nimbus: error: --frame-range %s --shard %s selects none of the %zu frames\n", o.frameRange.c_str(),
                 o.shard.c_str(), times.size());
    return kExitUsage;
  }
  warnPathObstructions(engine, times);

  // Where the images go.
  fs::path outDir, single;
  if (multi) {
    outDir = o.out.empty() ? fs::path("out/frames") : fs::path(o.out);
    if (hasImageExtension(outDir)) {
      std::fprintf(stderr, "nimbus: error: --out: a multi-frame render needs a folder, got the file name '%s'\n",
                   o.out.c_str());
      return 2;
    }
  } else {
    single = o.out.empty() ? fs::path("out/render.png") : fs::path(o.out);
    std::error_code isDir;
    if (!hasImageExtension(single) && !single.extension().empty() && !fs::is_directory(single, isDir)) {
      std::fprintf(stderr, "nimbus: error: --out: unsupported image extension '%s' (use .png or .exr, or name a folder)\n",
                   single.extension().string().c_str());
      return kExitUsage;
    }
    if (!hasImageExtension(single)) single /= "render.png";
    outDir = single.parent_path();
  }
  std::error_code ec;
  if (!outDir.empty()) fs::create_directories(outDir, ec);
  if (ec) return fail(Error(outDir.string(), "", "cannot create folder: " + ec.message()));
  // Before any work: the images must have somewhere to go.
  if (Status w = checkWritableFolder(outDir.empty() ? fs::path(".") : outDir); !w) return fail(w.error());
  if (Status fits = checkMemory({uint64_t(width), uint64_t(height), 64}, "an image of " + o.size); !fits)
    return fail(fits.error());
  // --video: the frames as they are rendered, at the path's own rate.
  double videoFps = o.fps;
  if (!o.video.empty()) {
    if (!multi) {
      std::fprintf(stderr, "nimbus: error: --video needs several frames (--frames N)\n");
      return kExitUsage;
    }
    if (!videoFormatKnown(o.video)) {
      std::fprintf(stderr, "nimbus: error: --video: no video container for '%s' (use .mp4, .mkv or .mov)\n", o.video.c_str());
      return kExitUsage;
    }
    if (width % 2 || height % 2) {
      std::fprintf(stderr, "nimbus: error: --video needs an even width and height, not %dx%d\n", width, height);
      return kExitUsage;
    }
    const fs::path folder = fs::path(o.video).parent_path();
    if (Status w = checkWritableFolder(folder.empty() ? fs::path(".") : folder); !w) return fail(w.error());
    if (!(videoFps > 0.0)) videoFps = t1 > t0 ? double(times.size() - 1) / (t1 - t0) : 30.0;
  }

  RenderSettings settings;
  // Ranks on one machine share its cores.
  settings.threads = o.threads > 0 || ranks.localSize <= 1
                         ? o.threads
                         : std::max(1, int(std::thread::hardware_concurrency()) / ranks.localSize);
  settings.tileSize = o.tile;
  settings.rayMode = o.rays == "single" ? RayMode::Single : RayMode::Packet;
  settings.shadows = !o.noShadows;
  o.mediaShadows.apply(settings);
  settings.samplesPerPixel = o.spp;
  float resolutionScale = 1.0f;
  if (o.maxError >= 0.0) {
    Result<float> chosen = chooseSettings(o, engine, settings, times);
    if (!chosen) return fail(chosen.error());
    resolutionScale = *chosen;
  }
  if (o.reference) {
    RenderConfig config;
    config.settings = settings;
    applyReference(engine.registry(), config);
    settings = config.settings;
    resolutionScale = config.resolutionScale;
    if (!o.quiet) std::fprintf(stderr, "nimbus: rendering the reference: %s\n", referenceDescription().c_str());
  }
  const int renderWidth = std::max(1, int(std::lround(width * resolutionScale)));
  const int renderHeight = std::max(1, int(std::lround(height * resolutionScale)));
  Renderer renderer(settings);
  Profiler profiler;
  FrameImage image;
  ToneMapSettings tone;
  tone.exposure = o.exposure;

  if (!o.quiet)
    std::fprintf(stderr, "nimbus: rendering %s, %zu frame%s at %dx%d on %d thread%s\n", scene->label.c_str(),
                 times.size(), multi ? "s" : "", width, height, renderer.threadCount(),
                 renderer.threadCount() == 1 ? "" : "s");
  std::unique_ptr<VideoEncoder> video;
  std::optional<Diagnostic> videoFailure;
  if (!o.video.empty()) {
    auto opened = VideoEncoder::open(o.video, width, height, videoFps);
    if (!opened) return fail(opened.error());
    video = std::move(*opened);
    if (!o.quiet)
      std::fprintf(stderr, "nimbus: encoding %s with %s at %.3g frames per second\n", o.video.c_str(),
                   video->codecName().c_str(), videoFps);
  }
  // A part of a run (frame_selection.h) names its timings, manifest and
  // journal after its label; --resume keeps the frames recorded as written.
  std::string label = selection->label();
  if (ranks.size > 1)
    label += (label.empty() ? "" : ".") + std::string("rank-") + std::to_string(ranks.rank) + "-of-" + std::to_string(ranks.size);
  const std::string suffix = label.empty() ? "" : "." + label;
  const std::string identity = multi ? runIdentity(o, times.size()) : "";
  auto frameName = [&](size_t i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04zu.png", i);
    return std::string(name);
  };
  // The run's frames, for its manifest: file, scene time, digest of the file's bytes.
  nlohmann::json manifestFrames = nlohmann::json::array();
  std::vector<size_t> toRender;
  std::optional<FrameJournal> journal;
  if (multi) {
    const std::map<std::string, std::string> recorded =
        o.resume ? recordedFrames(outDir, identity) : std::map<std::string, std::string>{};
    barrier(ranks);  // every rank has read the journals before any starts its own
    Result<FrameJournal> opened = FrameJournal::open(outDir / ("frames" + suffix + ".log"), identity);
    if (!opened) return fail(opened.error());
    journal.emplace(std::move(*opened));
    for (const size_t i : selected) {
      const fs::path png = outDir / frameName(i);
      fs::path exr = png;
      exr.replace_extension(".exr");
      const auto r = recorded.find(png.filename().string());
      if (r != recorded.end() && fs::is_regular_file(png, ec) && (!o.exr || fs::is_regular_file(exr, ec)) &&
          fileDigest(png) == r->second) {
        if (ranks.rank == 0) {  // rank 0 records the frames kept
          manifestFrames.push_back({{"file", png.filename().string()}, {"time", times[i]}, {"digest", r->second}});
          if (Status j = journal->add(png.filename().string(), times[i], r->second); !j) return fail(j.error());
        }
        continue;
      }
      toRender.push_back(i);
    }
    if (o.resume && !o.quiet && ranks.rank == 0)
      std::fprintf(stderr, "nimbus: --resume: %zu of this part's %zu frames are written already, %zu to render\n",
                   selected.size() - toRender.size(), selected.size(), toRender.size());
  } else {
    toRender = selected;
  }
  // A failure names the frames this part did not write (those written stay,
  // and are in its manifest).
  FrameSource source(ranks, o.schedule == "dynamic", toRender);
  auto failPart = [&](const Error& e, size_t current) {
    if (multi) {
      // This part's frames from the current one on (under dynamic
      // scheduling, only the current one is this rank's).
      std::vector<size_t> left{current};
      while (auto more = o.schedule == "dynamic" && ranks.size > 1 ? std::nullopt : source.next()) left.push_back(*more);
      std::string missing;
      size_t count = 0;
      for (const size_t f : left)
        if (++count <= 20) missing += (missing.empty() ? "" : " ") + std::to_string(f);
      if (count > 20) missing += " ... (" + std::to_string(count) + " in all)";
      const nlohmann::json manifest = {{"format", "nimbus-frames"}, {"version", 1}, {"identity", identity}, {"part", label},
                                       {"frames", manifestFrames}};
      (void)writeText(outDir / ("manifest" + suffix + ".json"), manifest.dump(1) + "\n");
      std::fprintf(stderr, "\nnimbus: error: %s\nnimbus: %sframes not written: %s (rerun with --resume to render only those)\n",
                   e.format().c_str(), ranks.size > 1 ? ("rank " + std::to_string(ranks.rank) + ": ").c_str() : "",
                   missing.c_str());
      return 1;
    }
    return fail(e);
  };
  Progress progress("render", toRender.size());
  const bool showProgress = !o.quiet && multi && ranks.rank == 0;  // rank 0 shows the whole job's
  std::vector<fs::path> written;
  while (const std::optional<size_t> nextFrame = source.next()) {
    const size_t i = *nextFrame;
    // A frame's time step is the whole run's (the frame before it in the
    // run, rendered here or not), so a part renders the run's pictures.
    const FrameTime ft{uint64_t(i), times[i], i ? times[i] - times[i - 1] : 0.0};
    profiler.beginFrame(ft.frameIndex, ft.seconds);
    const auto start = std::chrono::steady_clock::now();
    engine.update(ft, profiler);
    engine.prepareView(ft, renderWidth, renderHeight, profiler);
    FrameDescription frame = engine.extract(ft, renderWidth, renderHeight, profiler);
    Status rendered = renderer.render(frame, image, profiler);
    if (rendered && (renderWidth != width || renderHeight != height)) image = resampleImage(image, width, height);
    if (!rendered) {
      profiler.endFrame();
      if (showProgress) progress.finish();
      return failPart(rendered.error(), i);
    }
    {
      Profiler::Scope scope(profiler, "output");
      const fs::path png = multi ? outDir / frameName(i) : single;
      Status s = writeImage(png, image, tone);
      if (!s) return failPart(s.error(), i);
      written.push_back(png);
      // A failed encode stops the video, never the frames.
      if (video) {
        if (Status v = video->add(toneMap(image, tone)); !v) {
          videoFailure = v.error().diagnostics().front();
          std::fprintf(stderr, "\nnimbus: error: %s; the video is abandoned, the frames go on\n", videoFailure->format().c_str());
          video.reset();
        }
      }
      if (o.exr && png.extension() != ".exr") {
        fs::path exr = png;
        exr.replace_extension(".exr");
        Status e = writeExr(exr, image);
        if (!e) return failPart(e.error(), i);
        written.push_back(exr);
      }
      if (multi) {
        const std::string digest = fileDigest(png);
        manifestFrames.push_back({{"file", png.filename().string()}, {"time", times[i]}, {"digest", digest}});
        if (Status j = journal->add(png.filename().string(), times[i], digest); !j) return failPart(j.error(), i);
      }
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    profiler.record("frame", ms);
    profiler.endFrame();
    char detail[64];
    std::snprintf(detail, sizeof detail, "%.1f ms", ms);
    source.finished(i);
    if (showProgress) progress.update(source.finishedAll(), detail);
  }
  source.drain([&](size_t done) {
    if (showProgress) progress.update(done, "");
  });
  if (showProgress) progress.finish();
  if (video) {
    if (Status v = video->finish(); !v) {
      videoFailure = v.error().diagnostics().front();
      std::fprintf(stderr, "nimbus: error: %s; the %zu frames are in %s/\n", videoFailure->format().c_str(),
                   manifestFrames.size(), outDir.string().c_str());
    }
  }

  // Per-frame, per-system timings beside the images.
  const fs::path timingsBase = multi ? outDir / ("timings" + suffix) : fs::path(single).replace_extension("");
  const fs::path json = timingsBase.string() + (multi ? ".json" : ".timings.json");
  const fs::path csv = timingsBase.string() + (multi ? ".csv" : ".timings.csv");
  if (ranks.size > 1) {
    // Rank 0 writes the job's timings (every rank's frames) as one run's.
    const std::vector<std::string> all = gatherOnRankZero(ranks, profiler.toJson());
    if (ranks.rank == 0) {
      std::vector<std::pair<std::string, std::string>> parts;
      for (size_t r = 0; r < all.size(); ++r) parts.emplace_back("rank " + std::to_string(r), all[r]);
      Result<Profiler> merged = mergeTimings(parts);
      if (!merged) return fail(merged.error());
      const fs::path base = outDir / (selection->ranged ? "timings." + selection->label() : std::string("timings"));
      if (Status s = writeText(base.string() + ".json", merged->toJson()); !s) return fail(s.error());
      if (Status s = writeText(base.string() + ".csv", merged->toCsv()); !s) return fail(s.error());
    }
  } else {
    if (Status s = writeText(json, profiler.toJson()); !s) return fail(s.error());
    if (Status s = writeText(csv, profiler.toCsv()); !s) return fail(s.error());
  }
  // A folder of frames says which of its files this run wrote (frames are
  // never deleted: a longer earlier run's stay, and are named here).
  if (multi) {
    const nlohmann::json manifest = {{"format", "nimbus-frames"},
                                     {"version", 1},
                                     {"identity", identity},
                                     {"part", label},
                                     {"scene", o.scene.empty() ? "builtin:default" : o.scene},
                                     {"path", o.path},
                                     {"size", {width, height}},
                                     {"video", video && !videoFailure ? fs::path(o.video).filename().string() : ""},
                                     {"frames", manifestFrames}};
    if (Status s = writeText(outDir / ("manifest" + suffix + ".json"), manifest.dump(1) + "\n"); !s) return fail(s.error());
    std::set<std::string> ours;
    for (const auto& f : manifestFrames) ours.insert(f["file"].get<std::string>());
    size_t stale = 0;
    for (const auto& e : fs::directory_iterator(outDir, ec)) {
      const std::string n = e.path().filename().string();
      if (n.rfind("frame_", 0) == 0 && (n.ends_with(".png") || n.ends_with(".exr")) && !ours.count(n) &&
          !ours.count(fs::path(n).replace_extension(".png").string()))
        ++stale;
    }
    if (stale && !o.quiet && label.empty())
      std::fprintf(stderr, "nimbus: warning: %s holds %zu frame file%s this run did not write (manifest.json lists "
                           "this run's)\n", outDir.string().c_str(), stale, stale == 1 ? "" : "s");
  }

  if (o.stats) {
    std::fprintf(stdout, "%s", profiler.summaryTable().c_str());
    for (const FrameProfile& f : profiler.frames())
      for (const std::string& b : f.builds)
        std::fprintf(stdout, "built in frame %s: %s\n",
                     f.frameIndex == UINT64_MAX ? "-" : std::to_string(f.frameIndex).c_str(), b.c_str());
    for (const ModuleReport& m : engine.moduleReports())
      std::fprintf(stdout, "held by %s: %.1f MB, %s\n", m.name.c_str(), double(m.bytes) / 1048576.0, m.summary.c_str());
  }
  const uint64_t imagesWritten = sumOverRanks(ranks, written.size());
  if (ranks.size > 1 && ranks.rank != 0) return 0;
  if (!o.quiet) {
    if (ranks.size > 1)
      std::fprintf(stderr, "nimbus: %d ranks wrote %llu images to %s/ and the job's timings to %s/timings.json\n", ranks.size,
                   (unsigned long long)imagesWritten, outDir.string().c_str(), outDir.string().c_str());
    else if (multi)
      std::fprintf(stderr, "nimbus: wrote %zu images to %s/ and timings to %s, %s\n", written.size(),
                   outDir.string().c_str(), json.string().c_str(), csv.string().c_str());
    else
      for (const fs::path& p : written) std::fprintf(stderr, "nimbus: wrote %s\n", p.string().c_str());
    if (video && !videoFailure)
      std::fprintf(stderr, "nimbus: wrote %s (%s, %lld frames at %.3g fps)\n", o.video.c_str(), video->codecName().c_str(),
                   static_cast<long long>(video->frames()), videoFps);
  }
  if (videoFailure) return 1;  // said when it happened
  return 0;
}

}  // namespace

Command addRenderCommand(CLI::App& app) {
  auto o = std::make_shared<RenderOptions>();
  CLI::App* sub = app.add_subcommand(
      "render",
      "Render a scene to images. Without a scene, renders the built-in default scene.\n"
      "Writes PNG (tone-mapped), optionally EXR (linear RGB + Z depth), and per-frame timings\n"
      "(JSON and CSV) beside the images.");
  addMemoryLimitOption(sub);
  sub->add_option("scene", o->scene,
                  "scene file (JSON, docs/scene-format.md) or builtin:<name> (see `nimbus info --builtins`)");
  sub->add_option("--path", o->path,
                  "camera path file (JSON) that drives the scene's camera, or builtin:<name> (`nimbus info --builtins`)");
  auto* frames = sub->add_option("--frames", o->frames,
                                 "render N frames evenly spaced over the camera path (default: 1 frame at its start); without a path, 1/fps s apart (--fps)")
                     ->check(CLI::Range(1, 1000000));
  auto* time = sub->add_option("--time", o->time, "render one frame at scene time T (seconds)")->check(kFiniteNumber);
  time->excludes(frames);
  frames->excludes(time);
  sub->add_option("--size", o->size, "image size WIDTHxHEIGHT")->capture_default_str();
  sub->add_option("--out", o->out,
                  "output: an image file (.png or .exr) for one frame (default out/render.png),\n"
                  "a folder for several (default out/frames)");
  sub->add_flag("--exr", o->exr, "also write a linear EXR (R, G, B, Z) beside each PNG");
  sub->add_option("--video", o->video,
                  "with --frames: also encode the frames into this video (.mp4, .mkv, .mov; H.264 where FFmpeg has it)");
  sub->add_option("--fps", o->fps, "the video's frame rate (default: the path's, so it plays in real time); for a scene without a camera path, also the spacing of --frames")
      ->check(kFiniteNumber & CLI::Range(0.01, 1000.0));
  sub->add_option("--exposure", o->exposure, "linear exposure before tone mapping")->capture_default_str()->check(kFiniteNumber);
  sub->add_option("--spp", o->spp,
                  "anti-aliasing: N primary rays per pixel at fixed stratified offsets, averaged (bit-identical on any "
                  "thread count; the frame is rendered N times)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  sub->add_option("--threads", o->threads, "worker threads (0 = all cores)")->capture_default_str()->check(
      CLI::Range(0, 1024));
  sub->add_option("--tile", o->tile, "tile size in pixels (rounded up to a multiple of 4 for packet rays)")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  sub->add_option("--rays", o->rays, "primary and shadow rays as 16-wide packets or single rays")
      ->capture_default_str()
      ->check(CLI::IsMember({"packet", "single"}));
  sub->add_flag("--no-shadows", o->noShadows, "no sun shadows cast by surfaces (neither shadow rays nor the terrain's horizon map)");
  o->mediaShadows.add(sub);
  CLI::Option* maxError =
      sub->add_option("--max-error", o->maxError,
                      "choose the fastest settings of the accuracy report's front with RMSE <= E (linear HDR), verify "
                      "them against the reference on a sample of this render's frames at the report's size, and fall "
                      "back to finer front points if the bound fails (says which)")
          ->check(kFiniteNumber & CLI::Range(0.0, 1e30));
  sub->add_option("--accuracy-report", o->accuracyReport, "the `nimbus accuracy` report --max-error reads")
      ->capture_default_str();
  sub->add_flag("--no-verify", o->noVerify, "with --max-error: trust the report, render no verification frames")
      ->needs(maxError);
  sub->add_option("--verify-frames", o->verifyFrames, "with --max-error: frames of this render the choice is verified on")
      ->capture_default_str()
      ->check(CLI::Range(1, 100))
      ->needs(maxError);
  sub->add_flag("--reference", o->reference,
                "render with the reference settings `nimbus accuracy` compares against (exact, slow): the truth to look at")
      ->excludes(maxError);
  sub->add_option("--frame-range", o->frameRange,
                  "with --frames: render only the frames with index in [A, B) (A:B; A: to the end), named and timed as "
                  "in the whole run (for scheduler array jobs)");
  sub->add_option("--shard", o->shard,
                  "with --frames: render only the frames with index = i mod n (i/n, i from 0); the parts' timings "
                  "and manifests carry the part's name (join timings with `nimbus merge-timings`)");
  sub->add_flag("--resume", o->resume,
                "with --frames: keep the frames whose files exist and whose digests a manifest or journal in the "
                "folder records for the same scene, path, options and build; render the rest");
  sub->add_option("--schedule", o->schedule,
                  std::string("under mpirun: static (rank r renders every R-th frame) or dynamic (rank 0 hands out the "
                              "frames one at a time). MPI is ") +
                      (mpiCompiledIn() ? "compiled in" : "not compiled in: one process renders a run"))
      ->capture_default_str()
      ->check(CLI::IsMember({"static", "dynamic"}));
  sub->add_flag("--stats", o->stats, "print median and p95 per system and pass, and what was built");
  sub->add_flag("--quiet,-q", o->quiet, "no progress or summary on stderr");
  return [o, time] {
    o->timeGiven = time->count() > 0;
    const Ranks ranks = startRanks();
    const int status = runRender(*o, ranks);
    finishRanks(ranks, status != 0);
    return status;
  };
}

}  // namespace nimbus::app
