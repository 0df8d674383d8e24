#include "nimbus/volumes/compact_voxels.h"

#include <cmath>
#include <limits>

#include "nimbus/engine/parallel.h"

namespace nimbus {

std::shared_ptr<CompactVoxels> makeCompactVoxels(const VolumeGrid& grid) {
  const std::vector<float>& v = grid.values();
  const float lo = grid.minValue(), hi = grid.maxValue();
  auto none = std::make_shared<CompactVoxels>();
  if (v.empty() || !(std::abs(lo) < 16777216.0f && std::abs(hi) < 16777216.0f)) return none;
  if (lo != std::floor(lo) || hi - lo > 65535.0f) return none;
  const int bpv = hi - lo <= 255.0f ? 1 : 2;
  if (double(v.size()) * bpv + 4.0 > double(std::numeric_limits<int32_t>::max())) return none;
  // Every voxel an integer (checked in parallel; one flag per chunk).
  constexpr int kChunk = 1 << 16;
  const int chunks = int((v.size() + kChunk - 1) / kChunk);
  std::vector<uint8_t> integral(size_t(chunks), 1);
  auto c = std::make_shared<CompactVoxels>();
  c->bytesPerVoxel = bpv;
  c->offset = lo;
  c->dims = grid.dims();
  c->bytes.assign(v.size() * size_t(bpv) + 4, 0);
  uint8_t* out = c->bytes.data();
  parallelFor(0, chunks, 1, [&](IndexRange r) {
    for (int k = r.lo; k < r.hi; ++k) {
      const size_t end = std::min(v.size(), size_t(k + 1) * kChunk);
      for (size_t i = size_t(k) * kChunk; i < end; ++i) {
        const float s = v[i] - lo;  // exact: integers below 2^24
        if (s != std::floor(s)) {
          integral[size_t(k)] = 0;
          break;
        }
        const uint32_t u = uint32_t(s);
        if (bpv == 1) {
          out[i] = uint8_t(u);
        } else {
          out[2 * i] = uint8_t(u & 0xffu);
          out[2 * i + 1] = uint8_t(u >> 8);
        }
      }
    }
  });
  for (uint8_t ok : integral)
    if (!ok) return none;
  return c;
}

}  // namespace nimbus
