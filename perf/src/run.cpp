#include "nimbus/perf/run.h"

#include "build_info.h"  // generated: NIMBUS_COMPILER, NIMBUS_CXX_FLAGS, NIMBUS_BUILD_TYPE, NIMBUS_GIT_REVISION

#include <nlohmann/json.hpp>

#include "nimbus/engine/json_reader.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <chrono>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>

namespace nimbus {


std::string hex64(uint64_t v) {
  char s[17];
  std::snprintf(s, sizeof s, "%016llx", static_cast<unsigned long long>(v));
  return s;
}

std::string fileDigest(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  uint64_t h = 1469598103934665603ull;
  char c;
  while (in.get(c)) h = (h ^ uint8_t(c)) * 1099511628211ull;
  return hex64(h);
}

void describeMachineAndBuild(RunRecord& r) {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line))
    if (line.rfind("model name", 0) == 0) {
      const size_t colon = line.find(':');
      r.cpu = colon == std::string::npos ? line : line.substr(colon + 2);
      break;
    }
  if (r.cpu.empty()) r.cpu = "unknown";
  r.cores = int(std::thread::hardware_concurrency());
  r.compiler = NIMBUS_COMPILER;
  r.flags = NIMBUS_CXX_FLAGS;
  r.buildType = NIMBUS_BUILD_TYPE;
  r.revision = NIMBUS_GIT_REVISION;
}

double calibrationKernel() {
  const auto start = std::chrono::steady_clock::now();
  // A dependent chain of multiply-adds and a small table walk: neither
  // vectorisable away nor memory-bound.
  std::vector<uint32_t> table(4096);
  for (size_t i = 0; i < table.size(); ++i) table[i] = uint32_t(i * 2654435761u);
  double x = 1.0;
  uint32_t k = 1;
  for (int i = 0; i < 6000000; ++i) {
    x = x * 1.0000001 + 1e-9 * double(table[k & 4095]);
    k = k * 1664525u + 1013904223u;
  }
  volatile double sink = x;
  (void)sink;
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

std::vector<std::string> RunRecord::entries() const {
  std::set<std::string> names;
  for (const RunSample& s : samples)
    for (const auto& [k, v] : s.ms) names.insert(k);
  std::vector<std::string> out;
  if (names.count("frame")) out.push_back("frame");
  for (const std::string& n : names)
    if (n != "frame") out.push_back(n);
  return out;
}

std::vector<std::vector<double>> RunRecord::table(const std::string& entry) const {
  std::vector<std::vector<double>> t(size_t(std::max(runs, 0)), std::vector<double>(size_t(std::max(frames, 0)), 0.0));
  for (const RunSample& s : samples) {
    if (s.run < 0 || s.run >= runs || s.frame < 0 || s.frame >= frames) continue;
    auto it = s.ms.find(entry);
    if (it != s.ms.end()) t[size_t(s.run)][size_t(s.frame)] = it->second;
  }
  return t;
}

std::string toJson(const RunRecord& r) {
  nlohmann::ordered_json j;
  j["format"] = "nimbus-bench";
  j["version"] = 1;
  j["machine"] = {{"cpu", r.cpu}, {"cores", r.cores}, {"threads", r.threads}};
  j["build"] = {{"compiler", r.compiler}, {"flags", r.flags}, {"buildType", r.buildType}, {"revision", r.revision}};
  j["scene"] = {{"name", r.scene}, {"digest", r.sceneDigest}};
  j["path"] = {{"name", r.path}, {"digest", r.pathDigest}};
  j["size"] = {r.width, r.height};
  j["runs"] = r.runs;
  j["warmup"] = r.warmup;
  j["frames"] = r.frames;
  j["calibration"] = r.calibration;
  nlohmann::ordered_json samples = nlohmann::ordered_json::array();
  for (const RunSample& s : r.samples) {
    nlohmann::ordered_json m = nlohmann::ordered_json::object();
    for (const auto& [k, v] : s.ms) m[k] = v;
    samples.push_back({{"run", s.run}, {"frame", s.frame}, {"time", s.time}, {"digest", hex64(s.digest)}, {"ms", m}});
  }
  j["samples"] = samples;
  return j.dump(1) + "\n";
}

std::string toCsv(const RunRecord& r) {
  const std::vector<std::string> names = r.entries();
  std::ostringstream out;
  out << "run,frame,time,digest";
  for (const std::string& n : names) out << "," << n;
  out << "\n";
  for (const RunSample& s : r.samples) {
    out << s.run << "," << s.frame << "," << s.time << "," << hex64(s.digest);
    for (const std::string& n : names) {
      auto it = s.ms.find(n);
      out << ",";
      if (it != s.ms.end()) out << it->second;
    }
    out << "\n";
  }
  return out.str();
}

Result<RunRecord> parseRunJson(const std::string& text, const std::string& source) {
  Result<std::shared_ptr<JsonDocument>> doc = JsonDocument::parse(text, source);
  if (!doc) return doc.error();
  JsonDiagnostics diag(source);
  JsonObjectReader j((*doc)->root(), "", diag);
  if (j.string("format", "") != "nimbus-bench")
    return Error(source, "/format", "not a `nimbus bench` run (expected \"format\": \"nimbus-bench\")");
  RunRecord r;
  auto required = [&](JsonObjectReader& o, const std::string& key) {
    if (!o.has(key)) o.error("", "missing key '" + key + "'");
  };
  auto intIn = [](JsonObjectReader& o, const std::string& key, int fallback) {
    return int(o.integer(key, fallback, 0, 1 << 30));
  };
  required(j, "machine");
  if (auto m = j.object("machine")) {
    r.cpu = m->string("cpu", "");
    r.cores = intIn(*m, "cores", 0);
    r.threads = intIn(*m, "threads", 0);
  }
  required(j, "build");
  if (auto b = j.object("build")) {
    r.compiler = b->string("compiler", "");
    r.flags = b->string("flags", "");
    r.buildType = b->string("buildType", "");
    r.revision = b->string("revision", "");
  }
  for (const char* key : {"scene", "path"}) {
    required(j, key);
    if (auto o = j.object(key)) {
      (std::string(key) == "scene" ? r.scene : r.path) = o->string("name", "");
      (std::string(key) == "scene" ? r.sceneDigest : r.pathDigest) = o->string("digest", "");
    }
  }
  required(j, "size");
  if (const auto size = j.numbers("size", 2)) {
    r.width = int((*size)[0]);
    r.height = int((*size)[1]);
  }
  required(j, "runs");
  required(j, "frames");
  r.runs = intIn(j, "runs", 0);
  r.warmup = intIn(j, "warmup", 0);
  r.frames = intIn(j, "frames", 0);
  if (const nlohmann::json* c = j.raw("calibration")) {
    if (!c->is_array()) j.error("calibration", "expected an array of numbers");
    else
      for (const auto& x : *c) {
        if (!x.is_number()) {
          j.error("calibration", "expected an array of numbers");
          break;
        }
        r.calibration.push_back(x.get<double>());
      }
  }
  if (diag.ok() && (r.runs < 1 || r.frames < 1)) return Error(source, "/runs", "a run needs at least one run and one frame");
  required(j, "samples");
  j.objects("samples", [&](JsonObjectReader& s, size_t) {
    RunSample x;
    required(s, "run");
    required(s, "frame");
    x.run = intIn(s, "run", 0);
    x.frame = intIn(s, "frame", 0);
    x.time = s.number("time", 0.0);
    const std::string digest = s.string("digest", "");
    char* end = nullptr;
    x.digest = std::strtoull(digest.c_str(), &end, 16);
    if (digest.empty() || *end != '\0') s.error("digest", "expected a hexadecimal digest, got '" + digest + "'");
    if (const nlohmann::json* ms = s.raw("ms")) {
      if (!ms->is_object()) s.error("ms", "expected an object of milliseconds");
      else
        for (const auto& [k, v] : ms->items()) {
          if (!v.is_number()) {
            s.error("ms", "'" + k + "': expected a number");
            continue;
          }
          x.ms[k] = v.get<double>();
        }
    }
    if (diag.ok() && (x.run >= r.runs || x.frame >= r.frames))
      s.error("", "sample of run " + std::to_string(x.run) + ", frame " + std::to_string(x.frame) +
                      " is outside runs x frames");
    r.samples.push_back(std::move(x));
  });
  if (!diag.ok()) return diag.errors();
  return r;
}

Result<RunRecord> loadRun(const std::filesystem::path& file) {
  Result<std::string> text = readTextFile(file);
  if (!text) return text.error();
  return parseRunJson(*text, file.string());
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double x = q * double(v.size() - 1);
  const size_t i = size_t(std::floor(x));
  const size_t k = std::min(i + 1, v.size() - 1);
  return v[i] + (x - double(i)) * (v[k] - v[i]);
}

const char* verdictName(Verdict v) {
  switch (v) {
    case Verdict::Faster: return "faster";
    case Verdict::Slower: return "slower";
    default: return "same";
  }
}

bool Comparison::regression() const {
  return std::any_of(entries.begin(), entries.end(), [](const EntryComparison& e) { return e.verdict == Verdict::Slower; });
}

namespace {

// Pooled statistic of a [run][frame] table over chosen runs and frames.
double pooled(const std::vector<std::vector<double>>& t, const std::vector<size_t>& runs,
              const std::vector<size_t>& frames, double q, std::vector<double>& scratch) {
  scratch.clear();
  for (size_t r : runs)
    for (size_t f : frames) scratch.push_back(t[r][f]);
  return percentile(scratch, q);
}

}  // namespace

Comparison compareRuns(const RunRecord& base, const RunRecord& fresh, const CompareOptions& o) {
  Comparison c;
  if (base.sceneDigest != fresh.sceneDigest) c.warnings.push_back("the scenes differ (" + base.scene + " / " + fresh.scene + ")");
  if (base.pathDigest != fresh.pathDigest) c.warnings.push_back("the camera paths differ");
  if (base.width != fresh.width || base.height != fresh.height) c.warnings.push_back("the image sizes differ");
  if (base.cpu != fresh.cpu || base.threads != fresh.threads)
    c.warnings.push_back("the machines or thread counts differ (" + base.cpu + ", " + std::to_string(base.threads) +
                         " threads / " + fresh.cpu + ", " + std::to_string(fresh.threads) + " threads)");
  if (!base.calibration.empty() && !fresh.calibration.empty()) {
    const double a = percentile(base.calibration, 0.5), b = percentile(fresh.calibration, 0.5);
    const double drift = b / a - 1.0;
    if (std::abs(drift) > 0.5 * o.threshold) {
      char w[200];
      std::snprintf(w, sizeof w,
                    "the machine itself ran %+.0f%% %s during the new run (calibration kernel %.1f ms / %.1f ms): "
                    "verdicts reflect the machine, not only the code",
                    100.0 * drift, drift > 0 ? "slower" : "faster", b, a);
      c.warnings.push_back(w);
    }
  }
  const int frames = std::min(base.frames, fresh.frames);
  if (base.frames != fresh.frames) c.warnings.push_back("the runs have different frame counts; comparing the first " + std::to_string(frames));
  // Pictures: run 0 of each, frame by frame.
  std::map<int, uint64_t> baseDigest, newDigest;
  for (const RunSample& s : base.samples) if (s.run == 0) baseDigest[s.frame] = s.digest;
  for (const RunSample& s : fresh.samples) if (s.run == 0) newDigest[s.frame] = s.digest;
  int differing = 0, first = -1;
  for (int f = 0; f < frames; ++f)
    if (baseDigest[f] != newDigest[f]) {
      ++differing;
      if (first < 0) first = f;
    }
  if (differing > 0)
    c.warnings.push_back("the pictures differ in " + std::to_string(differing) + " of " + std::to_string(frames) +
                         " frames (first: frame " + std::to_string(first) + ")");

  std::set<std::string> common;
  for (const std::string& e : base.entries()) common.insert(e);
  std::vector<std::string> names;
  for (const std::string& e : fresh.entries())
    if (common.count(e)) names.push_back(e);
  std::mt19937_64 rng(o.seed);
  std::vector<double> scratch;
  for (const std::string& name : names) {
    auto tb = base.table(name), tn = fresh.table(name);
    std::vector<size_t> allFrames(static_cast<size_t>(frames)), runsB(static_cast<size_t>(base.runs)),
        runsN(static_cast<size_t>(fresh.runs));
    for (size_t i = 0; i < allFrames.size(); ++i) allFrames[i] = i;
    for (size_t i = 0; i < runsB.size(); ++i) runsB[i] = i;
    for (size_t i = 0; i < runsN.size(); ++i) runsN[i] = i;
    EntryComparison e;
    e.entry = name;
    e.baseMedian = pooled(tb, runsB, allFrames, 0.5, scratch);
    e.newMedian = pooled(tn, runsN, allFrames, 0.5, scratch);
    e.baseP95 = pooled(tb, runsB, allFrames, 0.95, scratch);
    e.newP95 = pooled(tn, runsN, allFrames, 0.95, scratch);
    auto rel = [](double a, double b) { return a > 0.0 ? b / a - 1.0 : (b > 0.0 ? 1.0 : 0.0); };
    e.median.estimate = rel(e.baseMedian, e.newMedian);
    e.p95.estimate = rel(e.baseP95, e.newP95);
    // Bootstrap: the same resampled frames for both (paired), runs resampled per side.
    std::vector<double> dm, dp;
    std::vector<size_t> fr(allFrames.size()), rb(runsB.size()), rn(runsN.size());
    for (int k = 0; k < o.resamples; ++k) {
      for (size_t& f : fr) f = size_t(rng() % allFrames.size());
      for (size_t& r : rb) r = size_t(rng() % runsB.size());
      for (size_t& r : rn) r = size_t(rng() % runsN.size());
      dm.push_back(rel(pooled(tb, rb, fr, 0.5, scratch), pooled(tn, rn, fr, 0.5, scratch)));
      dp.push_back(rel(pooled(tb, rb, fr, 0.95, scratch), pooled(tn, rn, fr, 0.95, scratch)));
    }
    e.median.low = percentile(dm, 0.025);
    e.median.high = percentile(dm, 0.975);
    e.p95.low = percentile(dp, 0.025);
    e.p95.high = percentile(dp, 0.975);
    e.tiny = e.baseMedian < 0.05 && e.newMedian < 0.05;
    if (!e.tiny) {
      if (e.median.low > o.threshold) e.verdict = Verdict::Slower;
      else if (e.median.high < -o.threshold) e.verdict = Verdict::Faster;
    }
    c.entries.push_back(e);
  }
  return c;
}

std::string formatComparison(const Comparison& c, double threshold) {
  std::ostringstream out;
  char line[320];
  std::snprintf(line, sizeof line, "%-40s %10s %10s %22s %10s %10s %22s  %s\n", "entry", "base med", "new med",
                "median change [95%]", "base p95", "new p95", "p95 change [95%]", "verdict");
  out << line;
  for (const EntryComparison& e : c.entries) {
    char m[40], p[40];
    std::snprintf(m, sizeof m, "%+.1f%% [%+.1f, %+.1f]", 100 * e.median.estimate, 100 * e.median.low, 100 * e.median.high);
    std::snprintf(p, sizeof p, "%+.1f%% [%+.1f, %+.1f]", 100 * e.p95.estimate, 100 * e.p95.low, 100 * e.p95.high);
    std::snprintf(line, sizeof line, "%-40s %10.3f %10.3f %22s %10.3f %10.3f %22s  %s\n", e.entry.c_str(), e.baseMedian,
                  e.newMedian, m, e.baseP95, e.newP95, p, e.tiny ? "same (under 0.05 ms)" : verdictName(e.verdict));
    out << line;
  }
  std::snprintf(line, sizeof line, "(ms; threshold %.1f%%: slower or faster when the whole 95%% interval of the median change lies beyond it)\n",
                100 * threshold);
  out << line;
  for (const std::string& w : c.warnings) out << "warning: " << w << "\n";
  return out.str();
}

namespace {

std::vector<double> perFrameMedian(const RunRecord& r, const std::string& entry) {
  const auto t = r.table(entry);
  std::vector<double> out;
  for (int f = 0; f < r.frames; ++f) {
    std::vector<double> v;
    for (int k = 0; k < r.runs; ++k) v.push_back(t[size_t(k)][size_t(f)]);
    out.push_back(percentile(v, 0.5));
  }
  return out;
}

std::string escape(const std::string& s) {
  std::string o;
  for (char ch : s) o += ch == '<' ? "&lt;" : ch == '>' ? "&gt;" : ch == '&' ? "&amp;" : std::string(1, ch);
  return o;
}

}  // namespace

std::string comparisonSvg(const RunRecord& base, const RunRecord& fresh, const Comparison& c) {
  // The frame, then up to 6 of the largest entries (by base median), one panel each.
  std::vector<const EntryComparison*> panels;
  for (const EntryComparison& e : c.entries)
    if (e.entry == "frame") panels.push_back(&e);
  std::vector<const EntryComparison*> rest;
  for (const EntryComparison& e : c.entries)
    if (e.entry != "frame" && e.entry != "view" && e.entry != "extract" && e.entry != "render") rest.push_back(&e);
  std::sort(rest.begin(), rest.end(), [](auto* a, auto* b) { return a->baseMedian > b->baseMedian; });
  for (size_t i = 0; i < rest.size() && i < 6; ++i) panels.push_back(rest[i]);
  const int W = 900, panelH = 150, top = 40;
  const int H = top + int(panels.size()) * (panelH + 30) + 20;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='12'>\n";
  s << "<rect width='100%' height='100%' fill='white'/>\n";
  s << "<text x='10' y='20' font-size='15'>frame time along the path: base (grey) against new (blue), median over runs, ms</text>\n";
  const int frames = std::min(base.frames, fresh.frames);
  for (size_t p = 0; p < panels.size(); ++p) {
    const EntryComparison& e = *panels[p];
    const int y0 = top + int(p) * (panelH + 30) + 20;
    const auto a = perFrameMedian(base, e.entry), b = perFrameMedian(fresh, e.entry);
    double hi = 1e-9;
    for (int f = 0; f < frames; ++f) hi = std::max({hi, a[size_t(f)], b[size_t(f)]});
    hi *= 1.1;
    const int x0 = 60, x1 = W - 20;
    s << "<text x='" << x0 << "' y='" << y0 - 5 << "'>" << escape(e.entry) << ": " << verdictName(e.verdict) << " ("
      << (e.median.estimate >= 0 ? "+" : "") << std::round(1000 * e.median.estimate) / 10 << "% median)</text>\n";
    s << "<rect x='" << x0 << "' y='" << y0 << "' width='" << x1 - x0 << "' height='" << panelH
      << "' fill='none' stroke='#999'/>\n";
    s << "<text x='5' y='" << y0 + 10 << "'>" << std::round(hi * 10) / 10 << "</text><text x='5' y='" << y0 + panelH
      << "'>0</text>\n";
    auto poly = [&](const std::vector<double>& v, const char* colour, const char* dash) {
      s << "<polyline fill='none' stroke='" << colour << "' stroke-width='1.5' stroke-dasharray='" << dash << "' points='";
      for (int f = 0; f < frames; ++f) {
        const double x = x0 + (frames > 1 ? double(f) / double(frames - 1) : 0.5) * (x1 - x0);
        const double y = y0 + panelH - v[size_t(f)] / hi * panelH;
        s << x << "," << y << " ";
      }
      s << "'/>\n";
    };
    poly(a, "#888", "4 2");
    poly(b, "#1f5fbf", "none");
  }
  s << "<text x='60' y='" << H - 5 << "'>frames 0 .. " << frames - 1 << " of the path</text>\n</svg>\n";
  return s.str();
}

}  // namespace nimbus
