// Min/max bricks for empty-space skipping, and the cell codes of the
// interval-coded MIP.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "nimbus/volumes/preintegration.h"
#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

// Bricks of 8^3 cells. Brick b covers the cells [8b, 8b + 8) of each axis,
// so its min and max are taken over the voxels 8b .. 8b + 8 (the cells' far
// corners included): every trilinear sample inside the brick lies in
// [min, max].
struct BrickGrid {
  static constexpr int kCells = 8;
  glm::ivec3 count{0};
  std::vector<float> minValue, maxValue;

  size_t index(int x, int y, int z) const { return (size_t(z) * size_t(count.y) + size_t(y)) * size_t(count.x) + size_t(x); }
  size_t bytes() const { return (minValue.size() + maxValue.size()) * sizeof(float); }
};
std::shared_ptr<BrickGrid> buildBricks(const VolumeGrid& grid);

// Per brick: 1 when no sample in it can contribute under this classification.
// Pre-integrated: the table is zero over the node-widened value range (so
// even the table's bilinear lookups there give exactly 0); post-classified:
// the TF's extinction is zero over [min, max].
std::vector<uint8_t> emptyBricks(const BrickGrid& bricks, const TransferFunction& tf,
                                 const PreintegrationTable2D* table);

// Interval codes for the fast MIP of paper 000 (Sec. 4.2), as its exact
// trilinear extension: the value axis is split into 16 intervals (I0 below
// `low`, I15 from `high` up, uniform between); each cell stores the codes of
// the smallest and the largest of its 8 corners (4 bits each).
struct MipCodes {
  glm::ivec3 cells{0};
  float low = 0.0f, high = 1.0f;
  std::vector<uint8_t> code;  // (minCode << 4) | maxCode, per cell

  int intervalOf(float v) const;
  float intervalLow(int c) const;   // lower bound of interval c (-inf for 0)
  float intervalHigh(int c) const;  // upper bound of interval c (+inf for 15)
  size_t index(int x, int y, int z) const { return (size_t(z) * size_t(cells.y) + size_t(y)) * size_t(cells.x) + size_t(x); }
  size_t bytes() const { return code.size(); }
};
std::shared_ptr<MipCodes> buildMipCodes(const VolumeGrid& grid, float low, float high);

}  // namespace nimbus
