// `nimbus accuracy` reports (what `render --max-error` reads).
#include "fuzz_support.h"
#include "nimbus/perf/accuracy.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  (void)nimbus::parseAccuracyReport(nimbus::fuzz::asText(data, size), "fuzz.json");
  return 0;
}
