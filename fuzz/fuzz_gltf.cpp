// glTF and GLB models, from memory (buffers by URI resolve in the fuzz folder).
#include "fuzz_support.h"
#include "nimbus/engine/gltf.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  (void)nimbus::loadGltfFromMemory(nimbus::fuzz::asText(data, size), "fuzz.gltf", nimbus::fuzz::folder());
  return 0;
}
