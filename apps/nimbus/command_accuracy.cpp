// `nimbus accuracy`: sweep every accuracy knob of the scene's effects, one at
// a time around the defaults (plus all-cheapest and all-finest), render the
// frames, and measure time and error against the reference renderer; write
// a Markdown report with a table per knob and an SVG plot of error against
// time with the Pareto front, and a JSON file that `render --max-error` reads.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "accuracy_support.h"
#include "commands.h"
#include "nimbus/content/knobs.h"
#include "nimbus/engine/image.h"
#include "nimbus/perf/accuracy.h"
#include "nimbus/perf/run.h"
#include "progress.h"
#include "scene_loading.h"

namespace nimbus::app {

namespace fs = std::filesystem;

namespace {

struct AccuracyOptions {
  std::string scene, path, size = "320x180", out = "out/accuracy";
  int frames = 3, threads = 0, repeat = 3;
  bool quiet = false;
};

struct Config {
  std::string label;   // "defaults", "terrain.pixelError = 0.5 px", ...
  std::string knob;    // the knob varied ("" for defaults and combinations)
  std::map<std::string, double> values;
  double ms = 0.0;
  ImageError error;
  bool front = false;
};

std::string fmt(const char* f, double v) {
  char s[64];
  std::snprintf(s, sizeof s, f, v);
  return s;
}

std::string plotSvg(const std::vector<Config>& configs, const std::vector<size_t>& front) {
  const int W = 900, H = 560, x0 = 70, x1 = W - 200, y0 = 30, y1 = H - 50;
  double tmin = INFINITY, tmax = 0, emin = INFINITY, emax = 0;
  for (const Config& c : configs) {
    tmin = std::min(tmin, c.ms), tmax = std::max(tmax, c.ms);
    const double e = std::max(c.error.rmse, 1e-7);
    emin = std::min(emin, e), emax = std::max(emax, e);
  }
  tmin *= 0.9, tmax *= 1.1;
  const double lemin = std::log10(emin) - 0.1, lemax = std::log10(emax) + 0.1;
  auto X = [&](double t) { return x0 + (t - tmin) / std::max(1e-9, tmax - tmin) * (x1 - x0); };
  auto Y = [&](double e) { return y1 - (std::log10(std::max(e, 1e-7)) - lemin) / std::max(1e-9, lemax - lemin) * (y1 - y0); };
  const char* colours[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                           "#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31", "#843c39"};
  std::map<std::string, int> knobColour;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='11'>\n"
    << "<rect width='100%' height='100%' fill='white'/>\n"
    << "<text x='" << x0 << "' y='18' font-size='14'>image error (RMSE, linear HDR, log scale) against median frame time</text>\n"
    << "<rect x='" << x0 << "' y='" << y0 << "' width='" << x1 - x0 << "' height='" << y1 - y0 << "' fill='none' stroke='#999'/>\n";
  for (int k = int(std::ceil(lemin)); k <= int(std::floor(lemax)); ++k)
    s << "<text x='5' y='" << Y(std::pow(10.0, k)) + 4 << "'>1e" << k << "</text><line x1='" << x0 << "' x2='" << x1
      << "' y1='" << Y(std::pow(10.0, k)) << "' y2='" << Y(std::pow(10.0, k)) << "' stroke='#eee'/>\n";
  s << "<text x='" << x0 << "' y='" << H - 25 << "'>" << fmt("%.0f ms", tmin) << "</text><text x='" << x1 - 50 << "' y='" << H - 25
    << "'>" << fmt("%.0f ms", tmax) << "</text><text x='" << (x0 + x1) / 2 - 60 << "' y='" << H - 8 << "'>median frame time</text>\n";
  s << "<polyline fill='none' stroke='black' stroke-width='1.5' points='";
  for (size_t i : front) s << X(configs[i].ms) << "," << Y(configs[i].error.rmse) << " ";
  s << "'/>\n";
  int legend = 0;
  for (const Config& c : configs) {
    const std::string key = c.knob.empty() ? c.label : c.knob;
    if (!knobColour.count(key)) {
      knobColour[key] = int(knobColour.size());
      s << "<circle cx='" << x1 + 15 << "' cy='" << y0 + 10 + 16 * legend << "' r='4' fill='" << colours[knobColour[key] % 14]
        << "'/><text x='" << x1 + 24 << "' y='" << y0 + 14 + 16 * legend << "'>" << key << "</text>\n";
      ++legend;
    }
    s << "<circle cx='" << X(c.ms) << "' cy='" << Y(c.error.rmse) << "' r='" << (c.front ? 5 : 3.5) << "' fill='"
      << colours[knobColour[key] % 14] << "' stroke='" << (c.front ? "black" : "none") << "'><title>" << c.label << ": "
      << fmt("%.1f ms", c.ms) << ", RMSE " << fmt("%.3g", c.error.rmse) << "</title></circle>\n";
  }
  s << "<text x='" << x1 + 10 << "' y='" << y0 + 20 + 16 * legend << "'>line: Pareto front</text>\n</svg>\n";
  return s.str();
}

int runAccuracy(const AccuracyOptions& o) {
  int width = 0, height = 0;
  if (!parseSize(o.size, width, height)) {
    std::fprintf(stderr, "nimbus: error: --size: expected WIDTHxHEIGHT, got '%s'\n", o.size.c_str());
    return 2;
  }
  Result<LoadedScene> sweep = loadSceneArgument(o.scene);
  if (!sweep) return fail(sweep.error());
  Result<LoadedScene> reference = loadSceneArgument(o.scene);
  if (!reference) return fail(reference.error());
  if (!o.path.empty()) {
    if (Status s = applyCameraPath(*sweep->engine, o.path, o.scene); !s) return fail(s.error());
    if (Status s = applyCameraPath(*reference->engine, o.path, o.scene); !s) return fail(s.error());
  }
  Engine& engine = *sweep->engine;
  std::vector<double> times;
  const double t0 = engine.pathStart(), t1 = engine.pathEnd();
  const int frames = t1 > t0 ? o.frames : 1;
  for (int i = 0; i < frames; ++i) times.push_back(frames > 1 ? t0 + (t1 - t0) * (i + 0.5) / frames : t0);

  RenderConfig defaults;
  defaults.settings.threads = o.threads;
  const std::vector<Knob> knobs = sceneKnobs(engine.registry());
  std::vector<Config> configs;
  auto baseValues = [&] {
    std::map<std::string, double> v;
    for (const Knob& k : knobs) v[k.name] = k.defaultValue;
    return v;
  };
  configs.push_back(Config{"defaults", "", baseValues()});
  for (const Knob& k : knobs)
    for (double v : k.values) {
      if (v == k.defaultValue) continue;
      Config c{k.name + " = " + k.label(v), k.name, baseValues()};
      c.values[k.name] = v;
      configs.push_back(c);
    }
  Config cheapest{"all cheapest", "", baseValues()}, finest{"all finest", "", baseValues()};
  for (const Knob& k : knobs) {
    cheapest.values[k.name] = k.values.front();
    finest.values[k.name] = k.values.back();
  }
  configs.push_back(cheapest);
  configs.push_back(finest);

  if (!o.quiet)
    std::fprintf(stderr, "nimbus: accuracy of %s: %zu knobs, %zu configurations, %d frame%s at %dx%d\n",
                 sweep->label.c_str(), knobs.size(), configs.size(), frames, frames == 1 ? "" : "s", width, height);
  Progress progress("accuracy", configs.size() + 1);
  RenderConfig refConfig = defaults;
  applyReference(reference->engine->registry(), refConfig);
  std::vector<FrameImage> refs, images;
  Status st = Ok{};
  const double refMs = renderFrames(*reference->engine, refConfig, times, width, height, 1, refs, st);
  if (!st) return fail(st.error());
  if (!o.quiet) progress.update(1, "reference " + fmt("%.0f ms", refMs));
  for (size_t i = 0; i < configs.size(); ++i) {
    Config& c = configs[i];
    RenderConfig rc = defaults;
    for (const Knob& k : knobs) k.apply(engine.registry(), rc, c.values[k.name]);
    c.ms = renderFrames(engine, rc, times, width, height, o.repeat, images, st);
    if (!st) return fail(st.error());
    c.error = aggregate(images, refs);
    if (!o.quiet) progress.update(i + 2, c.label + " " + fmt("%.0f ms", c.ms));
  }
  if (!o.quiet) progress.finish();
  std::vector<TradeoffPoint> points;
  for (const Config& c : configs) points.push_back({c.ms, c.error.rmse});
  const std::vector<size_t> front = paretoFront(points);
  for (size_t i : front) configs[i].front = true;

  // Files.
  const fs::path dir(o.out);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return fail(Error(dir.string(), "", "cannot create folder: " + ec.message()));
  RunRecord machine;
  describeMachineAndBuild(machine);
  char date[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
  const std::string sceneName = o.scene.empty() ? "builtin:default" : o.scene;
  nlohmann::ordered_json j;
  j["format"] = "nimbus-accuracy";
  j["version"] = 1;
  j["date"] = date;
  j["scene"] = sceneName;
  j["path"] = o.path.empty() ? "the scene's own" : o.path;
  j["size"] = {width, height};
  j["frames"] = times;
  j["machine"] = {{"cpu", machine.cpu}, {"cores", machine.cores}, {"threads", Renderer(defaults.settings).threadCount()}};
  j["build"] = {{"compiler", machine.compiler}, {"revision", machine.revision}};
  j["reference"] = {{"description", referenceDescription()}, {"ms", refMs}};
  j["metric"] = "rmse";
  for (const Config& c : configs) {
    nlohmann::ordered_json v = nlohmann::ordered_json::object();
    for (const auto& [k, x] : c.values) v[k] = x;
    j["configurations"].push_back({{"label", c.label}, {"knob", c.knob}, {"values", v}, {"ms", c.ms},
                                   {"rmse", c.error.rmse}, {"maxAbs", c.error.maxAbs},
                                   {"psnr", std::isfinite(c.error.psnr) ? c.error.psnr : 999.0}, {"ssim", c.error.ssim},
                                   {"front", c.front}});
  }
  if (Status w = writeText(dir / "accuracy.json", j.dump(1) + "\n"); !w) return fail(w.error());
  if (Status w = writeText(dir / "accuracy.svg", plotSvg(configs, front)); !w) return fail(w.error());
  std::ostringstream md;
  const Config& def = configs.front();
  md << "# Accuracy against time: " << sceneName << "\n\n"
     << "Generated " << date << " by `nimbus accuracy " << (o.scene.empty() ? "" : o.scene + " ")
     << (o.path.empty() ? "" : "--path " + o.path + " ") << "--frames " << o.frames << " --size " << o.size
     << " --out " << o.out << "` on " << machine.cpu << " (" << j["machine"]["threads"].get<int>() << " threads), "
     << machine.compiler << ", revision " << machine.revision << ".\n\n"
     << "Each knob is swept with the others at their defaults; every configuration renders " << times.size()
     << " frame(s) at " << width << "x" << height << " (a warm-up pass, then " << o.repeat << " timed passes) and is compared with the reference: "
     << referenceDescription() << " (" << fmt("%.0f", refMs) << " ms per frame). Time is the median frame "
     << "(update, view, extract, render); errors are in linear HDR radiance: RMSE, largest absolute difference, PSNR "
     << "(peak: the reference's brightest channel) and SSIM of luminance.\n\n"
     << "![error against time](accuracy.svg)\n\n"
     << "Defaults: " << fmt("%.1f ms", def.ms) << ", RMSE " << fmt("%.3g", def.error.rmse) << ", PSNR "
     << fmt("%.1f dB", def.error.psnr) << ", SSIM " << fmt("%.4f", def.error.ssim) << ".\n\n";
  auto row = [&](const std::string& name, const Config& c) {
    md << "| " << name << " | " << fmt("%.1f", c.ms) << " | " << fmt("%+.0f%%", 100.0 * (c.ms / def.ms - 1.0)) << " | "
       << fmt("%.3g", c.error.rmse) << " | " << fmt("%.3g", c.error.maxAbs) << " | "
       << (std::isfinite(c.error.psnr) ? fmt("%.1f", c.error.psnr) : std::string("inf")) << " | "
       << fmt("%.4f", c.error.ssim) << " | " << (c.front ? "yes" : "") << " |\n";
  };
  const char* header = "| setting | ms | time vs defaults | RMSE | max abs | PSNR dB | SSIM | on the front |\n|---|---|---|---|---|---|---|---|\n";
  for (const Knob& k : knobs) {
    md << "## " << k.name << ": " << k.description << "\n\n" << header;
    for (double v : k.values) {
      if (v == k.defaultValue) {
        row(k.label(v) + " (default)", def);
        continue;
      }
      for (const Config& c : configs)
        if (c.knob == k.name && c.values.at(k.name) == v) row(k.label(v), c);
    }
    md << "\n";
  }
  md << "## Combinations and the Pareto front\n\n" << header;
  row("all cheapest", configs[configs.size() - 2]);
  row("all finest", configs.back());
  md << "\nOn the front (fastest first): ";
  for (size_t n = 0; n < front.size(); ++n) md << (n ? "; " : "") << configs[front[n]].label;
  md << ".\n\n`nimbus render --max-error E --accuracy-report " << (dir / "accuracy.json").string()
     << "` picks the fastest configuration on the front with RMSE <= E.\n";
  if (Status w = writeText(dir / "accuracy.md", md.str()); !w) return fail(w.error());
  if (!o.quiet)
    std::fprintf(stderr, "nimbus: wrote %s, accuracy.svg and accuracy.json\n", (dir / "accuracy.md").string().c_str());
  return 0;
}

}  // namespace

Command addAccuracyCommand(CLI::App& app) {
  auto o = std::make_shared<AccuracyOptions>();
  CLI::App* sub = app.add_subcommand(
      "accuracy",
      "Sweep every accuracy knob of the scene's effects (one at a time around the defaults, plus all-cheapest\n"
      "and all-finest), render the frames, and measure median frame time and error against the reference\n"
      "renderer (RMSE, max abs, PSNR, SSIM). Writes accuracy.md (tables per knob), accuracy.svg (error\n"
      "against time with the Pareto front) and accuracy.json (for `render --max-error`).");
  addMemoryLimitOption(sub);
  sub->add_option("scene", o->scene, "scene file or builtin:<name> (default: the built-in default scene)");
  sub->add_option("--path", o->path, "camera path file or builtin:<name> (default: the scene's own)");
  sub->add_option("--frames", o->frames, "frames spread over the path")->capture_default_str()->check(CLI::Range(1, 1000));
  sub->add_option("--size", o->size, "image size WIDTHxHEIGHT")->capture_default_str();
  sub->add_option("--threads", o->threads, "worker threads (0 = all cores)")->capture_default_str();
  sub->add_option("--repeat", o->repeat, "timed passes over the frames per configuration (median of all)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  sub->add_option("--out", o->out, "report folder")->capture_default_str();
  sub->add_flag("--quiet,-q", o->quiet, "no progress on stderr");
  return [o] { return runAccuracy(*o); };
}

}  // namespace nimbus::app
