// The limit on memory whose size input decides (volume grids, height
// fields, cloud lattices, pre-integration tables, images): each such
// allocation is checked before it is made, so that a small file declaring
// terabytes is refused with a message instead of exhausting the machine.
// Default: half the physical memory; the CLI's `--memory-limit` sets it.
// One allocation at a time is checked, not their sum.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string>

#include "nimbus/engine/result.h"

namespace nimbus {

uint64_t memoryLimit();
void setMemoryLimit(uint64_t bytes);
uint64_t physicalMemory();

// Ok when the product of `factors` (bytes) fits the limit, computed without
// overflow; otherwise an error in `file`: "<what> needs 10.4 GB, more than
// the memory limit of 12.0 GB (--memory-limit)".
Status checkMemory(std::initializer_list<uint64_t> factors, const std::string& what, const std::string& file = "");

// "12.0 GB", "512 MB", "48 bytes".
std::string formatBytes(uint64_t bytes);

}  // namespace nimbus
