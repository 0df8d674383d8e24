#include "nimbus/engine/memory_budget.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>

namespace nimbus {

namespace {
std::atomic<uint64_t>& limit() {
  static std::atomic<uint64_t> l{physicalMemory() / 2};
  return l;
}
}  // namespace

uint64_t physicalMemory() {
  const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || pageSize <= 0) return uint64_t(8) << 30;  // unknown: assume 8 GB
  return uint64_t(pages) * uint64_t(pageSize);
}

uint64_t memoryLimit() { return limit().load(); }
void setMemoryLimit(uint64_t bytes) { limit().store(bytes); }

std::string formatBytes(uint64_t bytes) {
  char buf[64];
  if (bytes >= (uint64_t(1) << 30))
    std::snprintf(buf, sizeof buf, "%.1f GB", double(bytes) / double(uint64_t(1) << 30));
  else if (bytes >= (uint64_t(1) << 20))
    std::snprintf(buf, sizeof buf, "%.1f MB", double(bytes) / double(uint64_t(1) << 20));
  else
    std::snprintf(buf, sizeof buf, "%llu bytes", static_cast<unsigned long long>(bytes));
  return buf;
}

Status checkMemory(std::initializer_list<uint64_t> factors, const std::string& what, const std::string& file) {
  unsigned __int128 bytes = 1;
  bool overflow = false;
  for (uint64_t f : factors) {
    bytes *= f;
    if (bytes > ~uint64_t(0)) {
      overflow = true;
      bytes = ~uint64_t(0);
    }
  }
  if (!overflow && uint64_t(bytes) <= memoryLimit()) return Ok{};
  return Error(file, "", what + " needs " + (overflow ? std::string("more than 16 EB") : formatBytes(uint64_t(bytes))) +
                           ", more than the memory limit of " + formatBytes(memoryLimit()) + " (--memory-limit)");
}

}  // namespace nimbus
