#include "nimbus/engine/profiler.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

namespace nimbus {

const ProfileEntry* FrameProfile::find(const std::string& name) const {
  for (const ProfileEntry& e : entries)
    if (e.name == name) return &e;
  return nullptr;
}

double FrameProfile::counter(const std::string& name, double fallback) const {
  for (const ProfileCounter& c : counters)
    if (c.name == name) return c.value;
  return fallback;
}

Profiler::Scope::Scope(Profiler& profiler, std::string name)
    : profiler_(profiler), name_(std::move(name)), start_(std::chrono::steady_clock::now()) {}

Profiler::Scope::~Scope() {
  const auto end = std::chrono::steady_clock::now();
  profiler_.record(std::move(name_), std::chrono::duration<double, std::milli>(end - start_).count());
}

void Profiler::beginFrame(uint64_t frameIndex, double time) {
  NIMBUS_CHECK_MSG(!inFrame_, "beginFrame while frame " << frames_.back().frameIndex << " is open");
  frames_.push_back(FrameProfile{frameIndex, time, {}, {}, {}});
  inFrame_ = true;
}

void Profiler::endFrame() {
  NIMBUS_CHECK(inFrame_);
  inFrame_ = false;
}

FrameProfile& Profiler::current() {
  // Work outside a frame (scene loading, say) is collected in a frame of its own.
  if (!inFrame_) {
    if (frames_.empty() || frames_.back().frameIndex != UINT64_MAX)
      frames_.push_back(FrameProfile{UINT64_MAX, 0.0, {}, {}, {}});
  }
  return frames_.back();
}

void Profiler::record(std::string name, double milliseconds, bool cpuTime) {
  FrameProfile& f = current();
  for (ProfileEntry& e : f.entries) {
    if (e.name == name) {  // the same pass twice in a frame: accumulate
      e.milliseconds += milliseconds;
      e.ran = true;
      return;
    }
  }
  f.entries.push_back(ProfileEntry{std::move(name), milliseconds, true, cpuTime});
}

void Profiler::recordNotRun(std::string name) {
  current().entries.push_back(ProfileEntry{std::move(name), 0.0, false, false});
}

void Profiler::counter(std::string name, double value) {
  FrameProfile& f = current();
  for (ProfileCounter& c : f.counters) {
    if (c.name == name) {
      c.value += value;
      return;
    }
  }
  f.counters.push_back(ProfileCounter{std::move(name), value});
}

void Profiler::built(std::string what) { current().builds.push_back(std::move(what)); }

double quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double pos = std::clamp(q, 0.0, 1.0) * double(values.size() - 1);
  const size_t lo = size_t(pos);
  const size_t hi = std::min(lo + 1, values.size() - 1);
  const double frac = pos - double(lo);
  return values[lo] * (1.0 - frac) + values[hi] * frac;
}

std::vector<ProfileStat> Profiler::summarize() const {
  std::vector<std::string> order;
  std::map<std::string, std::vector<double>> samples;
  std::map<std::string, ProfileStat> stats;
  for (const FrameProfile& f : frames_) {
    if (f.frameIndex == UINT64_MAX) continue;  // work outside frames
    for (const ProfileEntry& e : f.entries) {
      auto [it, inserted] = stats.try_emplace(e.name);
      if (inserted) {
        order.push_back(e.name);
        it->second.name = e.name;
      }
      it->second.cpuTime = it->second.cpuTime || e.cpuTime;
      if (e.ran) {
        ++it->second.framesRun;
        samples[e.name].push_back(e.milliseconds);
      } else {
        ++it->second.framesNotRun;
      }
    }
  }
  std::vector<ProfileStat> out;
  for (const std::string& name : order) {
    ProfileStat s = stats[name];
    const std::vector<double>& v = samples[name];
    if (!v.empty()) {
      s.median = quantile(v, 0.5);
      s.p95 = quantile(v, 0.95);
      s.min = *std::min_element(v.begin(), v.end());
      s.max = *std::max_element(v.begin(), v.end());
      double sum = 0.0;
      for (double x : v) sum += x;
      s.mean = sum / double(v.size());
    }
    out.push_back(s);
  }
  return out;
}

std::string Profiler::toJson() const {
  nlohmann::json frames = nlohmann::json::array();
  for (const FrameProfile& f : frames_) {
    if (f.frameIndex == UINT64_MAX) continue;
    nlohmann::json jf;
    jf["frame"] = f.frameIndex;
    jf["time"] = f.time;
    nlohmann::json entries = nlohmann::json::object();
    nlohmann::json notRun = nlohmann::json::array();
    for (const ProfileEntry& e : f.entries) {
      if (e.ran)
        entries[e.name] = e.milliseconds;
      else
        notRun.push_back(e.name);
    }
    jf["ms"] = entries;
    jf["notRun"] = notRun;
    nlohmann::json counters = nlohmann::json::object();
    for (const ProfileCounter& c : f.counters) counters[c.name] = c.value;
    jf["counters"] = counters;
    jf["built"] = f.builds;
    frames.push_back(jf);
  }
  nlohmann::json summary = nlohmann::json::array();
  for (const ProfileStat& s : summarize()) {
    summary.push_back({{"name", s.name},
                       {"framesRun", s.framesRun},
                       {"framesNotRun", s.framesNotRun},
                       {"cpuTime", s.cpuTime},
                       {"medianMs", s.median},
                       {"p95Ms", s.p95},
                       {"meanMs", s.mean},
                       {"minMs", s.min},
                       {"maxMs", s.max}});
  }
  nlohmann::json root;
  root["frames"] = frames;
  root["summary"] = summary;
  return root.dump(2);
}

std::string Profiler::toCsv() const {
  std::vector<std::string> columns;
  for (const ProfileStat& s : summarize()) columns.push_back(s.name);
  std::ostringstream out;
  out << "frame,time";
  for (const std::string& c : columns) out << ',' << c;
  out << '\n';
  char buf[64];
  for (const FrameProfile& f : frames_) {
    if (f.frameIndex == UINT64_MAX) continue;
    out << f.frameIndex;
    std::snprintf(buf, sizeof buf, ",%.6f", f.time);
    out << buf;
    for (const std::string& c : columns) {
      out << ',';
      const ProfileEntry* e = f.find(c);
      if (e && e->ran) {
        std::snprintf(buf, sizeof buf, "%.4f", e->milliseconds);
        out << buf;
      }
    }
    out << '\n';
  }
  return out.str();
}

std::string Profiler::summaryTable() const {
  std::ostringstream out;
  char line[256];
  std::snprintf(line, sizeof line, "%-40s %8s %8s %8s %6s %7s\n", "pass", "median", "p95", "max", "runs", "notrun");
  out << line;
  for (const ProfileStat& s : summarize()) {
    const std::string name = s.cpuTime ? s.name + " (cpu)" : s.name;
    if (s.framesRun == 0) {
      std::snprintf(line, sizeof line, "%-40s %8s %8s %8s %6zu %7zu\n", name.c_str(), "-", "-", "-", s.framesRun,
                    s.framesNotRun);
    } else {
      std::snprintf(line, sizeof line, "%-40s %8.3f %8.3f %8.3f %6zu %7zu\n", name.c_str(), s.median, s.p95, s.max,
                    s.framesRun, s.framesNotRun);
    }
    out << line;
  }
  out << "(milliseconds; (cpu) = thread time summed over workers)\n";
  return out.str();
}

}  // namespace nimbus
