#include "nimbus/volumes/bricks.h"

#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

// Min and max of the bricks in `bricks` (brick indices).
void fillBricks(const VolumeGrid& grid, const GridBox& bricks, BrickGrid& b) {
  parallelFor(bricks.lo.z, bricks.hi.z + 1, 1, [&](IndexRange r) {
    for (int bz = r.begin(); bz != r.end(); ++bz)
      for (int by = bricks.lo.y; by <= bricks.hi.y; ++by)
        for (int bx = bricks.lo.x; bx <= bricks.hi.x; ++bx) {
          float lo = INFINITY, hi = -INFINITY;
          const glm::ivec3 v0 = glm::ivec3(bx, by, bz) * b.cells;
          const glm::ivec3 v1 = glm::min(v0 + b.cells, grid.dims() - 1);
          for (int z = v0.z; z <= v1.z; ++z)
            for (int y = v0.y; y <= v1.y; ++y)
              for (int x = v0.x; x <= v1.x; ++x) {
                const float v = grid.at(x, y, z);
                lo = std::min(lo, v);
                hi = std::max(hi, v);
              }
          b.minValue[b.index(bx, by, bz)] = lo;
          b.maxValue[b.index(bx, by, bz)] = hi;
          if (b.maxAround.empty()) continue;
          // maxAround: the voxels one more on every side (within the grid).
          const glm::ivec3 w0 = glm::max(v0 - 1, glm::ivec3(0)), w1 = glm::min(v1 + 1, grid.dims() - 1);
          float around = -INFINITY;
          for (int z = w0.z; z <= w1.z; ++z)
            for (int y = w0.y; y <= w1.y; ++y)
              for (int x = w0.x; x <= w1.x; ++x) around = std::max(around, grid.at(x, y, z));
          b.maxAround[b.index(bx, by, bz)] = around;
        }
  });
}

}  // namespace

std::shared_ptr<BrickGrid> buildBricks(const VolumeGrid& grid, int cellsPerBrick, bool around) {
  auto b = std::make_shared<BrickGrid>();
  b->cells = cellsPerBrick;
  const glm::ivec3 cells = grid.dims() - 1;
  b->count = (cells + cellsPerBrick - 1) / cellsPerBrick;
  const size_t n = size_t(b->count.x) * size_t(b->count.y) * size_t(b->count.z);
  b->minValue.assign(n, INFINITY);
  b->maxValue.assign(n, -INFINITY);
  if (around) b->maxAround.assign(n, -INFINITY);
  fillBricks(grid, GridBox{glm::ivec3(0), b->count - 1}, *b);
  return b;
}

GridBox BrickGrid::bricksHolding(const GridBox& voxels) const {
  if (voxels.empty()) return GridBox{};
  // Brick b reads the voxels cells b - 1 .. cells (b + 1) + 1 (min and max
  // the inner ones, cells b .. cells (b + 1); maxAround all of them).
  const glm::ivec3 lo = glm::max((voxels.lo - 2) / cells, glm::ivec3(0));
  const glm::ivec3 hi = glm::min((voxels.hi + 1) / cells, count - 1);
  return GridBox{lo, hi};
}

GridBox updateBricks(BrickGrid& bricks, const VolumeGrid& grid, const GridBox& written) {
  const GridBox changed = bricks.bricksHolding(written);
  if (!changed.empty()) fillBricks(grid, changed, bricks);
  return changed;
}

bool rangeEmpty(float lo, float hi, const TransferFunction& tf, const PreintegrationTable2D* table) {
  if (!table) return tf.maxExtinction(lo, hi) == 0.0;
  const PreintegrationParams& p = table->params();
  const double step = (p.valueMax - p.valueMin) / double(table->resolution() - 1);
  const int i0 = std::clamp(int(std::floor((lo - p.valueMin) / step)), 0, table->resolution() - 1);
  const int i1 = std::clamp(int(std::ceil((hi - p.valueMin) / step)), 0, table->resolution() - 1);
  // Zero over the whole block [i0, i1]^2: its widest segment (i0 -> i1)
  // has zero optical depth exactly when the TF is zero over the range.
  const PreintegratedSample& e = table->entry(i0, i1);
  return e.opticalDepth == 0.0f && e.color == vec3(0.0f) && table->entry(i0, i0).opticalDepth == 0.0f &&
         table->entry(i1, i1).opticalDepth == 0.0f;
}

namespace {

// 1 when no sample in brick i can contribute (see emptyBricks).
uint8_t brickEmpty(const BrickGrid& bricks, size_t i, const TransferFunction& tf, const PreintegrationTable2D* table) {
  return rangeEmpty(bricks.minValue[i], bricks.maxValue[i], tf, table);
}

}  // namespace

std::vector<uint8_t> emptyBricks(const BrickGrid& bricks, const TransferFunction& tf, const PreintegrationTable2D* table) {
  std::vector<uint8_t> empty(bricks.minValue.size(), 0);
  for (size_t i = 0; i < empty.size(); ++i) empty[i] = brickEmpty(bricks, i, tf, table);
  return empty;
}

void updateEmptyBricks(std::vector<uint8_t>& empty, const BrickGrid& bricks, const GridBox& changed,
                       const TransferFunction& tf, const PreintegrationTable2D* table) {
  for (int z = changed.lo.z; z <= changed.hi.z; ++z)
    for (int y = changed.lo.y; y <= changed.hi.y; ++y)
      for (int x = changed.lo.x; x <= changed.hi.x; ++x) {
        const size_t i = bricks.index(x, y, z);
        empty[i] = brickEmpty(bricks, i, tf, table);
      }
}

}  // namespace nimbus
