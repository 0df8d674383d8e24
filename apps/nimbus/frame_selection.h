// Which frames of a multi-frame render this process renders, for runs
// spread over machines (scheduler array jobs): --frame-range A:B keeps the
// frames with index in [A, B), --shard i/n those with index = i mod n;
// together, both. A frame's file name, scene time and picture depend only
// on its index in the whole run, so the shards of a run write exactly the
// files of the whole run.
//
// Each part writes its own timings and manifest (named after its label,
// e.g. "timings.shard-1-of-3.json"), and a journal of the frames it
// finished ("frames.<label>.log": a line per frame, appended and flushed
// after the frame's file is in place), so a killed part leaves a record of
// what it wrote. --resume keeps a frame whose file exists and whose digest
// a manifest or journal in the folder records for the same scene, path
// and size.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "nimbus/engine/profiler.h"
#include "nimbus/engine/result.h"

namespace nimbus::app {

struct FrameSelection {
  size_t first = 0, end = SIZE_MAX;  // --frame-range [first, end)
  size_t shard = 0, shards = 1;      // --shard shard/shards
  bool ranged = false;
  // "" for the whole run, else "frames-A-B", "shard-i-of-n" or both joined by '.'.
  std::string label() const;
  bool whole() const { return !ranged && shards == 1; }
  // The frame indices of a run of `frames` frames this part renders.
  std::vector<size_t> indices(size_t frames) const;
};

// "A:B" (B may be left out: to the end) and "i/n" (0 <= i < n).
Result<FrameSelection> parseFrameSelection(const std::string& range, const std::string& shard);

// What the folder's manifests and journals record of earlier runs with this
// identity (scene, path, size): frame file name -> digest.
std::map<std::string, std::string> recordedFrames(const std::filesystem::path& folder, const std::string& identity);

// A journal of the frames a part finished: one line per frame, flushed.
class FrameJournal {
 public:
  // Starts (truncates) the journal for this part; the identity is its first line.
  static Result<FrameJournal> open(const std::filesystem::path& file, const std::string& identity);
  Status add(const std::string& file, double time, const std::string& digest);
  FrameJournal(FrameJournal&&) noexcept;
  FrameJournal& operator=(FrameJournal&&) noexcept;
  ~FrameJournal();

 private:
  FrameJournal() = default;
  std::FILE* f_ = nullptr;
  std::filesystem::path path_;
};

// The timings of a run's parts (name, JSON text as render writes it) as
// one run's: every frame once, in order. Parts that share a frame are an
// error naming both.
Result<Profiler> mergeTimings(const std::vector<std::pair<std::string, std::string>>& parts);

}  // namespace nimbus::app
