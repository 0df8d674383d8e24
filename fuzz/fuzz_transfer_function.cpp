// Transfer-function files, then a pre-integration table of the result.
#include "fuzz_support.h"
#include "nimbus/media/preintegration.h"
#include "nimbus/media/transfer_function.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  auto tf = nimbus::loadTransferFunction(nimbus::fuzz::asFile(data, size, ".json"));
  if (tf) {
    nimbus::PreintegrationParams p;
    p.resolution = 16;
    p.valueMin = 0.0;
    p.valueMax = 1.0;
    (void)nimbus::PreintegrationTable2D::build(*tf, p, 1.0);
  }
  return 0;
}
