// Height fields: the first byte picks the format (PNG, TIFF or SRTM .hgt),
// the rest is the file.
#include "fuzz_support.h"
#include "nimbus/content/terrain_sources.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool ready = (nimbus::fuzz::init(), true);
  (void)ready;
  if (size < 1) return 0;
  static const char* kinds[] = {".png", ".tif", ".hgt"};
  const char* ext = kinds[data[0] % 3];
  (void)nimbus::loadHeightField(nimbus::fuzz::asFile(data + 1, size - 1, ext), nimbus::HeightFileParams{});
  return 0;
}
