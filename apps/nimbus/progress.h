// Progress for long multi-frame work: a redrawn bar on a terminal, plain
// lines otherwise (logs, CI).
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

namespace nimbus::app {

class Progress {
 public:
  Progress(std::string label, size_t total, FILE* out = stderr);
  // Call after item `done` (1-based) finished; `detail` is shown after the bar.
  void update(size_t done, const std::string& detail);
  void finish();

 private:
  std::string label_;
  size_t total_;
  FILE* out_;
  bool terminal_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point lastLine_;
};

}  // namespace nimbus::app
