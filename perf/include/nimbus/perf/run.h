// Performance runs on recorded camera paths (`nimbus bench`) and their
// comparison (`nimbus compare`): how users guard their frame times.
//
// A run replays a path N times and records, per frame, the wall time of
// every profiler entry (each update system, extract and its parts, the
// surface pass, each medium, output, and "frame"), the digest of the
// frame's linear image (so a run also proves the pictures did not change),
// the machine, the build, and digests of the scene and the path.
//
// Comparison: per entry, the change of the median and of the p95 between
// two runs, with a 95 % bootstrap interval that resamples frames (paired:
// the same path) and runs (run-to-run noise); verdict "slower" when the
// whole interval of the median change lies above +threshold, "faster" when
// it lies below -threshold, "same" otherwise.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "nimbus/engine/result.h"

namespace nimbus {

struct RunSample {
  int run = 0;
  int frame = 0;
  double time = 0.0;     // scene seconds
  uint64_t digest = 0;   // imageDigest of the frame
  std::map<std::string, double> ms;  // entry -> milliseconds ("frame" is the whole frame)
};

struct RunRecord {
  std::string cpu;
  int cores = 0;
  int threads = 0;
  std::string compiler, flags, buildType, revision;
  std::string scene, sceneDigest, path, pathDigest;
  int width = 0, height = 0;
  int runs = 0, warmup = 0, frames = 0;
  // Milliseconds of a fixed single-thread kernel (calibrationKernel()),
  // measured before every run: on shared machines the speed of the machine
  // itself drifts, and compare warns when the two runs' calibrations differ.
  std::vector<double> calibration;
  std::vector<RunSample> samples;

  std::vector<std::string> entries() const;  // every entry name, "frame" first
  // Milliseconds of an entry: [run][frame] (0 where a frame did not record it).
  std::vector<std::vector<double>> table(const std::string& entry) const;
};

std::string toJson(const RunRecord& r);
std::string toCsv(const RunRecord& r);
Result<RunRecord> parseRunJson(const std::string& text, const std::string& source);
Result<RunRecord> loadRun(const std::filesystem::path& file);

// The machine and the build this program runs on / was built with.
void describeMachineAndBuild(RunRecord& r);

// Runs a fixed arithmetic kernel (about 20 ms on a 2020s core) and returns its milliseconds.
double calibrationKernel();

// Digest of a file's bytes (FNV-1a 64), as 16 hex digits.
std::string fileDigest(const std::filesystem::path& file);
std::string hex64(uint64_t v);

struct Interval {
  double estimate = 0.0, low = 0.0, high = 0.0;  // relative change, 0.05 = 5 % slower
};

enum class Verdict { Faster, Same, Slower };
const char* verdictName(Verdict v);

struct EntryComparison {
  std::string entry;
  double baseMedian = 0.0, newMedian = 0.0, baseP95 = 0.0, newP95 = 0.0;  // ms
  Interval median, p95;
  Verdict verdict = Verdict::Same;
  bool tiny = false;  // both medians under 0.05 ms: too small to judge
};

struct Comparison {
  std::vector<EntryComparison> entries;  // "frame" first
  std::vector<std::string> warnings;     // different pictures, paths, machines
  bool regression() const;               // some entry is "slower"
};

struct CompareOptions {
  double threshold = 0.05;  // relative
  int resamples = 2000;
  uint64_t seed = 1;
};
Comparison compareRuns(const RunRecord& base, const RunRecord& fresh, const CompareOptions& options = {});
// The text table `nimbus compare` prints.
std::string formatComparison(const Comparison& c, double threshold);

// An SVG of frame time along the path, base against new (medians over
// runs), with the largest entries side by side below.
std::string comparisonSvg(const RunRecord& base, const RunRecord& fresh, const Comparison& c);

double percentile(std::vector<double> v, double q);  // linear interpolation, q in [0, 1]

}  // namespace nimbus
