// Camera path files, then the curve they make, sampled.
#include "fuzz_support.h"
#include "nimbus/engine/camera_path.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  auto path = nimbus::parseCameraPath(nimbus::fuzz::asText(data, size), "fuzz.json");
  if (path)
    for (int i = 0; i <= 16; ++i) (void)path->evaluate(path->startTime() + (path->endTime() - path->startTime()) * i / 16.0);
  return 0;
}
