// `nimbus bench` run records (what `nimbus compare` reads).
#include "fuzz_support.h"
#include "nimbus/perf/run.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  (void)nimbus::parseRunJson(nimbus::fuzz::asText(data, size), "fuzz.json");
  return 0;
}
