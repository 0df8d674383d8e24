// Min/max bricks: for empty-space skipping (8^3 cells) and the fast MIP
// (4^3 cells).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "nimbus/media/preintegration.h"
#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

// Bricks of n^3 cells. Brick b covers the cells [nb, nb + n) of each axis,
// so its min and max are taken over the voxels nb .. nb + n (the cells' far
// corners included): every trilinear sample inside the brick lies in
// [min, max].
struct BrickGrid {
  int cells = 8;  // per brick edge
  glm::ivec3 count{0};
  std::vector<float> minValue, maxValue;
  // The max over the brick's voxels and one more on every side: a bound on
  // every sample within a voxel of the brick, so that the fast MIP bounds a
  // stretch of ray by its brick alone (the traversal's rounding moves a
  // brick's ends by far less than a voxel). Empty unless asked for
  // (buildBricks' `around`: the MIP's bricks).
  std::vector<float> maxAround;

  size_t index(int x, int y, int z) const { return (size_t(z) * size_t(count.y) + size_t(y)) * size_t(count.x) + size_t(x); }
  size_t bytes() const { return (minValue.size() + maxValue.size() + maxAround.size()) * sizeof(float); }
  // The bricks whose min, max and maxAround read any of `voxels` (brick indices).
  GridBox bricksHolding(const GridBox& voxels) const;
};
std::shared_ptr<BrickGrid> buildBricks(const VolumeGrid& grid, int cells = 8, bool around = false);
// After the voxels in `written` changed: recomputes the bricks that hold
// them (equal to buildBricks on the edited grid); returns those bricks.
GridBox updateBricks(BrickGrid& bricks, const VolumeGrid& grid, const GridBox& written);

// True when no sample whose trilinear value lies in [lo, hi] can contribute
// under this classification, nor any segment between two such samples.
// Pre-integrated: the table is zero over the node-widened value range (so
// even the table's bilinear lookups there give exactly 0); post-classified:
// the TF's extinction is zero over [lo, hi].
bool rangeEmpty(float lo, float hi, const TransferFunction& tf, const PreintegrationTable2D* table);

// Per brick: 1 when its [min, max] is empty (rangeEmpty).
std::vector<uint8_t> emptyBricks(const BrickGrid& bricks, const TransferFunction& tf,
                                 const PreintegrationTable2D* table);
// Recomputes the flags of the bricks in `changed` (brick indices).
void updateEmptyBricks(std::vector<uint8_t>& empty, const BrickGrid& bricks, const GridBox& changed,
                       const TransferFunction& tf, const PreintegrationTable2D* table);


}  // namespace nimbus
