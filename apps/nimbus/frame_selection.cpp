#include "frame_selection.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

namespace nimbus::app {

namespace fs = std::filesystem;

std::string FrameSelection::label() const {
  std::string out;
  if (ranged) out = "frames-" + std::to_string(first) + "-" + (end == SIZE_MAX ? std::string("end") : std::to_string(end));
  if (shards > 1) {
    if (!out.empty()) out += '.';
    out += "shard-" + std::to_string(shard) + "-of-" + std::to_string(shards);
  }
  return out;
}

std::vector<size_t> FrameSelection::indices(size_t frames) const {
  std::vector<size_t> out;
  for (size_t i = first; i < std::min(end, frames); ++i)
    if (i % shards == shard) out.push_back(i);
  return out;
}

namespace {

bool parseCount(const std::string& s, size_t& out) {
  if (s.empty() || s.size() > 12) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  out = size_t(std::stoull(s));
  return true;
}

}  // namespace

Result<FrameSelection> parseFrameSelection(const std::string& range, const std::string& shard) {
  FrameSelection s;
  if (!range.empty()) {
    const size_t colon = range.find(':');
    size_t a = 0, b = SIZE_MAX;
    if (colon == std::string::npos || !parseCount(range.substr(0, colon), a) ||
        (colon + 1 < range.size() && !parseCount(range.substr(colon + 1), b)))
      return Error("--frame-range", "", "expected A:B (frame indices, B excluded; A: for the rest), got '" + range + "'");
    if (b <= a) return Error("--frame-range", "", "'" + range + "' holds no frame (B must be above A)");
    s.first = a;
    s.end = b;
    s.ranged = true;
  }
  if (!shard.empty()) {
    const size_t slash = shard.find('/');
    size_t i = 0, n = 0;
    if (slash == std::string::npos || !parseCount(shard.substr(0, slash), i) || !parseCount(shard.substr(slash + 1), n))
      return Error("--shard", "", "expected i/n (this part's number from 0, and the number of parts), got '" + shard + "'");
    if (n == 0 || i >= n) return Error("--shard", "", "'" + shard + "': i must be below n, and n above 0");
    s.shard = i;
    s.shards = n;
  }
  return s;
}

std::map<std::string, std::string> recordedFrames(const fs::path& folder, const std::string& identity) {
  std::map<std::string, std::string> out;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(folder, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("manifest", 0) == 0 && e.path().extension() == ".json") {
      std::ifstream in(e.path());
      const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
      if (!j.is_object() || j.value("identity", std::string()) != identity || !j.contains("frames") || !j["frames"].is_array())
        continue;
      for (const nlohmann::json& f : j["frames"])
        if (f.is_object() && f.contains("file") && f.contains("digest") && f["file"].is_string() && f["digest"].is_string())
          out[f["file"].get<std::string>()] = f["digest"].get<std::string>();
    } else if (name.rfind("frames", 0) == 0 && e.path().extension() == ".log") {
      std::ifstream in(e.path());
      std::string line;
      if (!std::getline(in, line) || line != "identity " + identity) continue;
      while (std::getline(in, line)) {  // "FILE TIME DIGEST"; a cut last line is ignored
        std::istringstream fields(line);
        std::string file, time, digest, extra;
        if (fields >> file >> time >> digest && !(fields >> extra) && digest.size() == 16) out[file] = digest;
      }
    }
  }
  return out;
}

Result<FrameJournal> FrameJournal::open(const fs::path& file, const std::string& identity) {
  FrameJournal j;
  j.path_ = file;
  j.f_ = std::fopen(file.c_str(), "w");
  if (!j.f_) return Error(file.string(), "", "cannot write the run's journal");
  if (std::fprintf(j.f_, "identity %s\n", identity.c_str()) < 0 || std::fflush(j.f_) != 0)
    return Error(file.string(), "", "cannot write the run's journal");
  return j;
}

Status FrameJournal::add(const std::string& file, double time, const std::string& digest) {
  if (std::fprintf(f_, "%s %.17g %s\n", file.c_str(), time, digest.c_str()) < 0 || std::fflush(f_) != 0)
    return Error(path_.string(), "", "cannot write the run's journal");
  return Ok{};
}

FrameJournal::FrameJournal(FrameJournal&& o) noexcept : f_(o.f_), path_(std::move(o.path_)) { o.f_ = nullptr; }

FrameJournal& FrameJournal::operator=(FrameJournal&& o) noexcept {
  if (this != &o) {
    if (f_) std::fclose(f_);
    f_ = o.f_;
    path_ = std::move(o.path_);
    o.f_ = nullptr;
  }
  return *this;
}

FrameJournal::~FrameJournal() {
  if (f_) std::fclose(f_);
}

}  // namespace nimbus::app
