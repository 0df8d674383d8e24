// Per-frame scoped timers for systems and render passes.
//
// Each frame records, in order, the named entries that ran (with wall-clock
// milliseconds) and the systems that were skipped because their view was empty
// ("not run"). Names are hierarchical by convention: "update/cameraPath",
// "extract", "render/surfaces", "render/media/homogeneousMedium", "output".
// Entries measured inside the parallel tile loop are thread time summed over
// workers and are marked as such (cpuTime).
//
// Thread safety: record() and counters are main-thread only; the renderer
// accumulates per-thread times itself and reports the sums after the loop.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "nimbus/engine/result.h"

namespace nimbus {

struct ProfileEntry {
  std::string name;
  double milliseconds = 0.0;
  bool ran = true;
  bool cpuTime = false;  // summed thread time inside a parallel region, not wall time
};

struct ProfileCounter {
  std::string name;
  double value = 0.0;
};

struct FrameProfile {
  uint64_t frameIndex = 0;
  double time = 0.0;  // scene time in seconds
  std::vector<ProfileEntry> entries;
  std::vector<ProfileCounter> counters;
  std::vector<std::string> builds;  // derived data built this frame, with the reason

  const ProfileEntry* find(const std::string& name) const;
  double counter(const std::string& name, double fallback = 0.0) const;
};

struct ProfileStat {
  std::string name;
  size_t framesRun = 0;
  size_t framesNotRun = 0;
  bool cpuTime = false;
  double median = 0.0;
  double p95 = 0.0;
  double mean = 0.0;
  double min = 0.0;
  double max = 0.0;
};

class Profiler {
 public:
  class Scope {
   public:
    Scope(Profiler& profiler, std::string name);
    ~Scope();
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    Profiler& profiler_;
    std::string name_;
    std::chrono::steady_clock::time_point start_;
  };

  void beginFrame(uint64_t frameIndex, double time);
  void endFrame();
  bool inFrame() const { return inFrame_; }

  void record(std::string name, double milliseconds, bool cpuTime = false);
  void recordNotRun(std::string name);
  void counter(std::string name, double value);
  void built(std::string what);  // e.g. "embree BVH for mesh 'ground' (first use)"

  const std::vector<FrameProfile>& frames() const { return frames_; }
  const FrameProfile* lastFrame() const { return frames_.empty() ? nullptr : &frames_.back(); }
  void clear() { frames_.clear(); }

  // Median, p95, mean, min, max per entry name over all frames, in the order
  // names first appear.
  std::vector<ProfileStat> summarize() const;

  // Per-frame timings as JSON (an array of frames with entries and counters)
  // and as CSV (one row per frame, one column per entry name; "not run" cells
  // are empty).
  std::string toJson() const;
  std::string toCsv() const;
  // A text table of summarize(), for --stats.
  std::string summaryTable() const;

 private:
  FrameProfile& current();
  std::vector<FrameProfile> frames_;
  bool inFrame_ = false;
};

// The q-quantile (0..1) of the values by linear interpolation between order
// statistics; 0 for an empty input.
double quantile(std::vector<double> values, double q);

}  // namespace nimbus
