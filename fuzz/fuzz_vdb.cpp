// OpenVDB cloud files.
#include "fuzz_support.h"
#include "nimbus/content/clouds.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  nimbus::VdbImportParams p;
  p.maxCells = 32;
  (void)nimbus::importVdbCloud(nimbus::fuzz::asFile(data, size, ".vdb"), p);
  return 0;
}
