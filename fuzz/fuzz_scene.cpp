// Scene files: every component of every subsystem (fullSceneSchema).
#include "fuzz_support.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/engine/scene_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  (void)nimbus::parseScene(nimbus::fuzz::asText(data, size), "fuzz.json", nimbus::fuzz::folder(),
                           nimbus::fullSceneSchema());
  return 0;
}
