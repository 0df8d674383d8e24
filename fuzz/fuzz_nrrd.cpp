// NRRD volumes, read from a file as users give them.
#include "fuzz_support.h"
#include "nimbus/content/volume_loaders.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  (void)nimbus::loadVolume(nimbus::fuzz::asFile(data, size, ".nrrd"));
  return 0;
}
