// A lossless narrow copy of a grid's voxels for the hot ray-casting
// kernels (issue 18). When every voxel is an integer and the values span
// at most 2^16 (8-bit and 16-bit scans: Colin27, CT), the copy holds each
// voxel as `value - offset` in one or two bytes. A kernel then gathers 32
// bits at a voxel, which hold it and its +x neighbour, so a trilinear
// sample costs 4 gathers instead of 8, and the grid's working set in the
// caches falls to 1/4 (1/2). The values read back are the same floats
// (integers below 2^24 convert exactly; offset + stored is exact), so the
// samples, and the images, are the same bits as from the float grid.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

struct CompactVoxels {
  int bytesPerVoxel = 0;  // 1 or 2; 0: the grid has no such copy (its values are not such integers)
  float offset = 0.0f;    // value = offset + stored
  glm::ivec3 dims{0};
  std::vector<uint8_t> bytes;  // x fastest, as VolumeGrid; 4 bytes of padding at the end (32-bit gathers)

  size_t sizeBytes() const { return bytes.size(); }
};

// The copy; without bytes (bytesPerVoxel 0) when the grid's values are not
// integers spanning at most 2^16, or the grid is too large for 32-bit byte
// offsets (the answer is kept too, so the grid is looked at once).
std::shared_ptr<CompactVoxels> makeCompactVoxels(const VolumeGrid& grid);

}  // namespace nimbus
