// Shared by the fuzz harnesses: each input as a file when the loader reads
// files, and a small memory limit so that inputs declaring gigabytes are
// refused by the limit (the mechanism under test), not by the fuzzer's RSS
// limit.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "nimbus/engine/log.h"
#include "nimbus/engine/memory_budget.h"

namespace nimbus::fuzz {

inline void init() {
  setMemoryLimit(uint64_t(256) << 20);
  setLogLevel(LogLevel::Error);
}

inline std::filesystem::path folder() {
  static const std::filesystem::path f = [] {
    const auto p = std::filesystem::temp_directory_path() / ("nimbus-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(p);
    return p;
  }();
  return f;
}

// The input written to <folder>/input<extension>.
inline std::filesystem::path asFile(const uint8_t* data, size_t size, const std::string& extension) {
  const std::filesystem::path p = folder() / ("input" + extension);
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return p;
}

inline std::string asText(const uint8_t* data, size_t size) { return std::string(reinterpret_cast<const char*>(data), size); }

}  // namespace nimbus::fuzz
