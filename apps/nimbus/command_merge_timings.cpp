// `nimbus merge-timings OUT.json PART.json...`: joins the per-frame timings
// of a run's parts (render --shard / --frame-range) into one file, as the
// whole run would have written it: every frame once, in frame order, with
// the summary (median, p95, ...) over all of them.
#include <cstdio>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "nimbus/engine/json_reader.h"
#include "nimbus/engine/profiler.h"
#include "frame_selection.h"
#include "scene_loading.h"

namespace nimbus::app {

namespace fs = std::filesystem;

namespace {

struct MergeOptions {
  std::string out;
  std::vector<std::string> parts;
};

}  // namespace

Result<Profiler> mergeTimings(const std::vector<std::pair<std::string, std::string>>& parts) {
  // frame index -> (part file, its JSON); cpu-time names from the summaries.
  std::map<uint64_t, std::pair<std::string, nlohmann::json>> frames;
  std::set<std::string> cpuTime;
  for (const auto& [part, text] : parts) {
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (!j.is_object() || !j.contains("frames") || !j["frames"].is_array())
      return Error(part, "", "not a timings file of `nimbus render` (expected an object with \"frames\")");
    if (j.contains("summary") && j["summary"].is_array())
      for (const nlohmann::json& s : j["summary"])
        if (s.is_object() && s.value("cpuTime", false) && s.contains("name") && s["name"].is_string())
          cpuTime.insert(s["name"].get<std::string>());
    size_t index = 0;
    for (const nlohmann::json& f : j["frames"]) {
      const std::string where = "/frames/" + std::to_string(index++);
      if (!f.is_object() || !f.contains("frame") || !f["frame"].is_number_unsigned() || !f.contains("time") ||
          !f["time"].is_number() || !f.contains("ms") || !f["ms"].is_object())
        return Error(part, where, "expected a frame with \"frame\", \"time\" and \"ms\"");
      const uint64_t frame = f["frame"].get<uint64_t>();
      if (auto it = frames.find(frame); it != frames.end())
        return Error(part, where, "frame " + std::to_string(frame) + " is also in " + it->second.first + ": the parts overlap");
      frames[frame] = {part, f};
    }
  }
  Profiler merged;
  for (const auto& [frame, entry] : frames) {
    const nlohmann::json& f = entry.second;
    merged.beginFrame(frame, f["time"].get<double>());
    for (const auto& [name, ms] : f["ms"].items())
      if (ms.is_number()) merged.record(name, ms.get<double>(), cpuTime.count(name) > 0);
    if (f.contains("notRun") && f["notRun"].is_array())
      for (const nlohmann::json& n : f["notRun"])
        if (n.is_string()) merged.recordNotRun(n.get<std::string>());
    if (f.contains("counters") && f["counters"].is_object())
      for (const auto& [name, v] : f["counters"].items())
        if (v.is_number()) merged.counter(name, v.get<double>());
    if (f.contains("built") && f["built"].is_array())
      for (const nlohmann::json& b : f["built"])
        if (b.is_string()) merged.built(b.get<std::string>());
    merged.endFrame();
  }
  return merged;
}

namespace {

int runMerge(const MergeOptions& o) {
  std::vector<std::pair<std::string, std::string>> texts;
  for (const std::string& part : o.parts) {
    Result<std::string> text = readTextFile(part);
    if (!text) return fail(text.error());
    texts.emplace_back(part, std::move(*text));
  }
  Result<Profiler> made = mergeTimings(texts);
  if (!made) return fail(made.error());
  const Profiler& merged = *made;
  std::set<uint64_t> frames;
  for (const FrameProfile& f : merged.frames()) frames.insert(f.frameIndex);
  fs::path csv = o.out;
  csv.replace_extension(".csv");
  if (Status s = writeText(o.out, merged.toJson()); !s) return fail(s.error());
  if (Status s = writeText(csv, merged.toCsv()); !s) return fail(s.error());
  // Frames missing between the first and the last: a part not merged (or not run).
  std::string gaps;
  size_t missing = 0;
  if (!frames.empty())
    for (uint64_t i = *frames.begin(); i < *frames.rbegin(); ++i)
      if (!frames.count(i) && ++missing <= 20) gaps += (gaps.empty() ? "" : " ") + std::to_string(i);
  std::fprintf(stderr, "nimbus: merged %zu frames from %zu files into %s and %s\n", frames.size(), o.parts.size(),
               o.out.c_str(), csv.string().c_str());
  if (missing) {
    std::fprintf(stderr, "nimbus: warning: %zu frames between %llu and %llu are in no part: %s%s\n", missing,
                 (unsigned long long)*frames.begin(), (unsigned long long)*frames.rbegin(), gaps.c_str(),
                 missing > 20 ? " ..." : "");
    return 1;
  }
  return 0;
}

}  // namespace

Command addMergeTimingsCommand(CLI::App& app) {
  auto o = std::make_shared<MergeOptions>();
  CLI::App* sub = app.add_subcommand(
      "merge-timings",
      "Join the timings of a run's parts (render --shard or --frame-range) into one timings file (JSON and CSV),\n"
      "every frame once, in order, with the summary over all of them. Overlapping parts are an error; frames\n"
      "missing between the first and the last are named (exit status 1).");
  sub->add_option("out", o->out, "the merged timings file (.json; the .csv is written beside it)")->required();
  sub->add_option("parts", o->parts, "the parts' timings files (timings.<part>.json)")->required()->expected(1, -1);
  return [o] { return runMerge(*o); };
}

}  // namespace nimbus::app
