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
#include <optional>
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
  std::vector<std::string> only;  // --knobs: sweep these alone (the others stay at their defaults)
  int frames = 3, threads = 0, repeat = 3, walk = 6;
  bool quiet = false;
};

struct Config {
  std::string label;   // "defaults", "terrain.pixelError = 0.5 px", ...
  std::string knob;    // the knob varied ("" for defaults and combinations, "joint" for the walk)
  std::map<std::string, double> values;
  double ms = 0.0, msP10 = 0.0, msP90 = 0.0;  // median frame time and its 10th-90th percentile interval
  ImageError error;
  bool front = false;
};

std::string fmt(const char* f, double v) {
  char s[64];
  std::snprintf(s, sizeof s, f, v);
  return s;
}

// "Nice" tick values covering [lo, hi]: 1, 2 or 5 times a power of ten apart.
std::vector<double> ticks(double lo, double hi, int wanted) {
  const double raw = (hi - lo) / std::max(1, wanted);
  const double power = std::pow(10.0, std::floor(std::log10(std::max(raw, 1e-12))));
  double step = power;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * power >= raw) {
      step = m * power;
      break;
    }
  std::vector<double> out;
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step) out.push_back(t);
  return out;
}

// Error (log) against time: every configuration as a point with its time
// interval (10th-90th percentile), each knob's sweep as a line of its own
// colour through the defaults, the joint walk dashed, the Pareto front black.
std::string plotSvg(const std::vector<Config>& configs, const std::vector<size_t>& front,
                    const std::vector<Knob>& knobs) {
  const int W = 960, H = 580, x0 = 80, x1 = W - 250, y0 = 36, y1 = H - 60;
  double tmin = INFINITY, tmax = 0, emin = INFINITY, emax = 0;
  for (const Config& c : configs) {
    tmin = std::min(tmin, c.msP10 > 0 ? c.msP10 : c.ms), tmax = std::max(tmax, std::max(c.ms, c.msP90));
    const double e = std::max(c.error.rmse, 1e-7);
    emin = std::min(emin, e), emax = std::max(emax, e);
  }
  // Time on a log axis when it spans more than 20x (the reference-like
  // settings are far slower than the rest), else linear.
  const bool logTime = tmax > 20.0 * std::max(tmin, 1e-6);
  if (logTime) {
    tmin = std::pow(10.0, std::floor(std::log10(std::max(tmin, 1e-3)) * 10.0) / 10.0);
    tmax = std::pow(10.0, std::ceil(std::log10(tmax) * 10.0) / 10.0);
  } else {
    const double span = std::max(1e-6, tmax - tmin);
    tmin = std::max(0.0, tmin - 0.05 * span), tmax += 0.05 * span;
  }
  const double lemin = std::floor(std::log10(emin) - 0.05), lemax = std::ceil(std::log10(emax) + 0.05);
  auto X = [&](double t) {
    const double f = logTime ? (std::log10(std::max(t, tmin)) - std::log10(tmin)) / (std::log10(tmax) - std::log10(tmin))
                             : (t - tmin) / std::max(1e-9, tmax - tmin);
    return x0 + f * (x1 - x0);
  };
  auto Y = [&](double e) { return y1 - (std::log10(std::max(e, 1e-7)) - lemin) / std::max(1e-9, lemax - lemin) * (y1 - y0); };
  // Colour-blind-safe hues first (Okabe-Ito), then more.
  const char* colours[] = {"#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7", "#56b4e9", "#f0e442", "#000000",
                           "#8c564b", "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#843c39", "#637939", "#8c6d31"};
  std::map<std::string, int> colourOf;
  for (const Config& c : configs) {
    const std::string key = c.knob.empty() ? c.label : c.knob;
    if (!colourOf.count(key)) colourOf[key] = int(colourOf.size());
  }
  auto colour = [&](const std::string& key) { return colours[colourOf[key] % 16]; };
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='11'>\n"
    << "<rect width='100%' height='100%' fill='white'/>\n"
    << "<text x='" << x0 << "' y='20' font-size='14'>image error (RMSE, linear HDR, log scale) against median frame time</text>\n";
  // Axes with values.
  for (int k = int(lemin); k <= int(lemax); ++k) {
    const double y = Y(std::pow(10.0, k));
    s << "<line x1='" << x0 << "' x2='" << x1 << "' y1='" << y << "' y2='" << y << "' stroke='#ddd'/>"
      << "<text x='" << x0 - 8 << "' y='" << y + 4 << "' text-anchor='end'>1e" << k << "</text>\n";
    for (int m = 2; m <= 9 && k < int(lemax); ++m) {
      const double ym = Y(m * std::pow(10.0, k));
      s << "<line x1='" << x0 << "' x2='" << x0 + 4 << "' y1='" << ym << "' y2='" << ym << "' stroke='#999'/>\n";
    }
  }
  std::vector<double> timeTicks;
  if (logTime) {
    for (int k = int(std::floor(std::log10(tmin))); k <= int(std::ceil(std::log10(tmax))); ++k)
      for (double m : {1.0, 2.0, 5.0})
        if (m * std::pow(10.0, k) >= tmin && m * std::pow(10.0, k) <= tmax) timeTicks.push_back(m * std::pow(10.0, k));
  } else {
    timeTicks = ticks(tmin, tmax, 8);
  }
  for (double t : timeTicks) {
    const double x = X(t);
    s << "<line x1='" << x << "' x2='" << x << "' y1='" << y0 << "' y2='" << y1 << "' stroke='#eee'/>"
      << "<line x1='" << x << "' x2='" << x << "' y1='" << y1 << "' y2='" << y1 + 5 << "' stroke='#666'/>"
      << "<text x='" << x << "' y='" << y1 + 18 << "' text-anchor='middle'>" << fmt(t < 10 ? "%.3g" : "%.0f", t) << "</text>\n";
  }
  s << "<rect x='" << x0 << "' y='" << y0 << "' width='" << x1 - x0 << "' height='" << y1 - y0 << "' fill='none' stroke='#666'/>\n"
    << "<text x='" << (x0 + x1) / 2 << "' y='" << H - 22 << "' text-anchor='middle'>median frame time (ms" << (logTime ? ", log scale" : "")
    << "; bars: 10th to 90th percentile)</text>\n"
    << "<text transform='translate(18," << (y0 + y1) / 2 << ") rotate(-90)' text-anchor='middle'>RMSE against the reference</text>\n";
  // Each knob's sweep as a line through the defaults, by knob value.
  const Config* defaults = configs.empty() ? nullptr : &configs.front();
  for (const Knob& k : knobs) {
    std::vector<std::pair<double, const Config*>> line;
    for (const Config& c : configs)
      if (c.knob == k.name) line.emplace_back(c.values.at(k.name), &c);
    if (line.empty()) continue;
    if (defaults) line.emplace_back(k.defaultValue, defaults);
    std::sort(line.begin(), line.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    s << "<polyline fill='none' stroke='" << colour(k.name) << "' stroke-width='1.5' stroke-opacity='0.8' points='";
    for (const auto& [v, c] : line) s << X(c->ms) << "," << Y(c->error.rmse) << " ";
    s << "'/>\n";
  }
  // The joint walk, from all-cheapest.
  std::vector<const Config*> walk;
  for (const Config& c : configs)
    if (c.label == "all cheapest" || c.knob == "joint") walk.push_back(&c);
  if (walk.size() > 1) {
    s << "<polyline fill='none' stroke='" << colour("joint") << "' stroke-width='1.5' stroke-dasharray='5,3' points='";
    for (const Config* c : walk) s << X(c->ms) << "," << Y(c->error.rmse) << " ";
    s << "'/>\n";
  }
  s << "<polyline fill='none' stroke='black' stroke-width='2.5' stroke-opacity='0.35' points='";
  for (size_t i : front) s << X(configs[i].ms) << "," << Y(configs[i].error.rmse) << " ";
  s << "'/>\n";
  for (const Config& c : configs) {
    const std::string key = c.knob.empty() ? c.label : c.knob;
    const double y = Y(c.error.rmse);
    if (c.msP90 > c.msP10)
      s << "<line x1='" << X(c.msP10) << "' x2='" << X(c.msP90) << "' y1='" << y << "' y2='" << y << "' stroke='" << colour(key)
        << "' stroke-opacity='0.6'/>\n";
    s << "<circle cx='" << X(c.ms) << "' cy='" << y << "' r='" << (c.front ? 5 : 3.5) << "' fill='" << colour(key)
      << "' stroke='" << (c.front ? "black" : "none") << "'><title>" << c.label << ": " << fmt("%.2f ms", c.ms) << " ("
      << fmt("%.2f", c.msP10) << "-" << fmt("%.2f", c.msP90) << "), RMSE " << fmt("%.3g", c.error.rmse) << "</title></circle>\n";
  }
  int legend = 0;
  for (const auto& [key, index] : colourOf) {
    (void)index;
    const int y = y0 + 10 + 16 * legend++;
    s << "<line x1='" << x1 + 10 << "' x2='" << x1 + 24 << "' y1='" << y << "' y2='" << y << "' stroke='" << colour(key)
      << "' stroke-width='2'" << (key == "joint" ? " stroke-dasharray='5,3'" : "") << "/><circle cx='" << x1 + 17 << "' cy='" << y
      << "' r='3.5' fill='" << colour(key) << "'/><text x='" << x1 + 30 << "' y='" << y + 4 << "'>"
      << (key == "joint" ? "joint walk from all cheapest" : key) << "</text>\n";
  }
  const int y = y0 + 14 + 16 * legend;
  s << "<line x1='" << x1 + 10 << "' x2='" << x1 + 24 << "' y1='" << y << "' y2='" << y
    << "' stroke='black' stroke-width='2.5' stroke-opacity='0.35'/><text x='" << x1 + 30 << "' y='" << y + 4
    << "'>Pareto front (ringed points)</text>\n</svg>\n";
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
  std::vector<Knob> knobs = sceneKnobs(engine.registry());
  if (!o.only.empty()) {
    std::vector<Knob> chosen;
    for (const std::string& name : o.only) {
      const auto k = std::find_if(knobs.begin(), knobs.end(), [&](const Knob& x) { return x.name == name; });
      if (k == knobs.end()) {
        std::string names;
        for (const Knob& x : knobs) names += (names.empty() ? "" : ", ") + x.name;
        std::fprintf(stderr, "nimbus: error: --knobs: this scene has no knob '%s' (it has: %s)\n", name.c_str(),
                     names.c_str());
        return 2;
      }
      if (std::none_of(chosen.begin(), chosen.end(), [&](const Knob& x) { return x.name == name; })) chosen.push_back(*k);
    }
    knobs = std::move(chosen);
  }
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
  const double refMs = renderFrames(*reference->engine, refConfig, times, width, height, 1, refs, st).median;
  if (!st) return fail(st.error());
  if (!o.quiet) progress.update(1, "reference " + fmt("%.0f ms", refMs));
  auto measure = [&](Config& c) -> Status {
    RenderConfig rc = defaults;
    for (const Knob& k : knobs) k.apply(engine.registry(), rc, c.values[k.name]);
    const FrameTimes t = renderFrames(engine, rc, times, width, height, o.repeat, images, st);
    if (!st) return st;
    c.ms = t.median, c.msP10 = t.p10, c.msP90 = t.p90;
    c.error = aggregate(images, refs);
    return Ok{};
  };
  for (size_t i = 0; i < configs.size(); ++i) {
    if (Status m = measure(configs[i]); !m) return fail(m.error());
    if (!o.quiet) progress.update(i + 2, configs[i].label + " " + fmt("%.0f ms", configs[i].ms));
  }
  if (!o.quiet) progress.finish();
  // The joint search: a greedy walk from all-cheapest. Each step tries every
  // knob one value finer than now (together with what earlier steps chose)
  // and takes the step that removes the most error per millisecond added
  // (any step that is not slower and removes error first), for --walk steps
  // or until no step removes error. It finds combinations the one-at-a-time
  // sweep cannot, and each point it passes is measured like the others.
  const size_t swept = configs.size();
  if (o.walk > 0 && !knobs.empty()) {
    Config current = configs[swept - 2];  // all cheapest, measured
    std::map<std::string, size_t> at;
    for (const Knob& k : knobs) at[k.name] = 0;
    auto sameValues = [&](const Config& a, const Config& b) { return a.values == b.values; };
    Progress walkProgress("joint search", size_t(o.walk));
    for (int step = 1; step <= o.walk; ++step) {
      std::optional<Config> best;
      double bestGain = -INFINITY;
      for (const Knob& k : knobs) {
        if (at[k.name] + 1 >= k.values.size()) continue;
        Config c = current;
        c.values[k.name] = k.values[at[k.name] + 1];
        c.knob = "joint";
        c.label = "joint " + std::to_string(step) + ": " + k.name + " = " + k.label(c.values[k.name]);
        const auto known = std::find_if(configs.begin(), configs.end(), [&](const Config& x) { return sameValues(x, c); });
        if (known != configs.end()) {
          const std::string label = c.label;
          c = *known;
          c.label = label, c.knob = "joint";
        } else if (Status m = measure(c); !m) {
          return fail(m.error());
        }
        const double removed = current.error.rmse - c.error.rmse, added = c.ms - current.ms;
        if (!(removed > 0.0)) continue;
        const double gain = added <= 0.0 ? INFINITY : removed / added;
        if (gain > bestGain) bestGain = gain, best = c;
      }
      if (!best) break;
      for (const Knob& k : knobs)
        if (best->values[k.name] != current.values[k.name]) ++at[k.name];
      current = *best;
      configs.push_back(current);
      if (!o.quiet) walkProgress.update(size_t(step), current.label + " " + fmt("%.0f ms", current.ms));
    }
    if (!o.quiet) walkProgress.finish();
  }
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
                                   {"msP10", c.msP10}, {"msP90", c.msP90},
                                   {"rmse", c.error.rmse}, {"maxAbs", c.error.maxAbs},
                                   {"psnr", std::isfinite(c.error.psnr) ? c.error.psnr : 999.0}, {"ssim", c.error.ssim},
                                   {"front", c.front}});
  }
  if (Status w = writeText(dir / "accuracy.json", j.dump(1) + "\n"); !w) return fail(w.error());
  if (Status w = writeText(dir / "accuracy.svg", plotSvg(configs, front, knobs)); !w) return fail(w.error());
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
    md << "| " << name << " | " << fmt("%.1f", c.ms) << " (" << fmt("%.1f", c.msP10) << "-" << fmt("%.1f", c.msP90) << ") | " << fmt("%+.0f%%", 100.0 * (c.ms / def.ms - 1.0)) << " | "
       << fmt("%.3g", c.error.rmse) << " | " << fmt("%.3g", c.error.maxAbs) << " | "
       << (std::isfinite(c.error.psnr) ? fmt("%.1f", c.error.psnr) : std::string("inf")) << " | "
       << fmt("%.4f", c.error.ssim) << " | " << (c.front ? "yes" : "") << " |\n";
  };
  const char* header = "| setting | ms (p10-p90) | time vs defaults | RMSE | max abs | PSNR dB | SSIM | on the front |\n|---|---|---|---|---|---|---|---|\n";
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
  row("all cheapest", configs[swept - 2]);
  row("all finest", configs[swept - 1]);
  for (size_t i = swept; i < configs.size(); ++i) row(configs[i].label, configs[i]);
  if (configs.size() > swept)
    md << "\nThe joint rows are a greedy walk from all-cheapest: each step makes the knob one value finer that "
          "removes the most error per millisecond added.\n";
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
      "Sweep every accuracy knob of the scene's effects (one at a time around the defaults, plus all-cheapest,\n"
      "all-finest and a greedy joint walk from all-cheapest), render the frames, and measure median frame time\n"
      "(with its 10th-90th percentile) and error against the reference\n"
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
  sub->add_option("--walk", o->walk,
                  "steps of the joint search: a greedy walk from all-cheapest, one knob finer per step (0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0, 100));
  sub->add_option("--out", o->out, "report folder")->capture_default_str();
  sub->add_option("--knobs", o->only,
                  "sweep only these knobs (comma-separated names, e.g. fog.resolution,cloud.resolution); the others stay "
                  "at their defaults, and all-cheapest, all-finest and the walk combine only these")
      ->delimiter(',');
  sub->add_flag("--quiet,-q", o->quiet, "no progress on stderr");
  return [o] { return runAccuracy(*o); };
}

}  // namespace nimbus::app
