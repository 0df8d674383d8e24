// Raw volumes: the JSON sidecar is the input; its data file is a fixed
// 4x4x4 uint8 block beside it (data.raw), so sidecars that name it load.
#include "fuzz_support.h"
#include "nimbus/content/volume_loaders.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = [] {
    nimbus::fuzz::init();
    std::ofstream(nimbus::fuzz::folder() / "data.raw", std::ios::binary) << std::string(64, '\x20');
    return true;
  }();
  (void)ready;
  (void)nimbus::loadVolume(nimbus::fuzz::asFile(data, size, ".json"));
  return 0;
}
