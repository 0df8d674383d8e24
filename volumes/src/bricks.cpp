#include "nimbus/volumes/bricks.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace nimbus {

std::shared_ptr<BrickGrid> buildBricks(const VolumeGrid& grid, int cellsPerBrick) {
  auto b = std::make_shared<BrickGrid>();
  b->cells = cellsPerBrick;
  const glm::ivec3 cells = grid.dims() - 1;
  b->count = (cells + cellsPerBrick - 1) / cellsPerBrick;
  const size_t n = size_t(b->count.x) * size_t(b->count.y) * size_t(b->count.z);
  b->minValue.assign(n, INFINITY);
  b->maxValue.assign(n, -INFINITY);
  tbb::parallel_for(tbb::blocked_range<int>(0, b->count.z), [&](const tbb::blocked_range<int>& r) {
    for (int bz = r.begin(); bz != r.end(); ++bz)
      for (int by = 0; by < b->count.y; ++by)
        for (int bx = 0; bx < b->count.x; ++bx) {
          float lo = INFINITY, hi = -INFINITY;
          const glm::ivec3 v0 = glm::ivec3(bx, by, bz) * cellsPerBrick;
          const glm::ivec3 v1 = glm::min(v0 + cellsPerBrick, grid.dims() - 1);
          for (int z = v0.z; z <= v1.z; ++z)
            for (int y = v0.y; y <= v1.y; ++y)
              for (int x = v0.x; x <= v1.x; ++x) {
                const float v = grid.at(x, y, z);
                lo = std::min(lo, v);
                hi = std::max(hi, v);
              }
          b->minValue[b->index(bx, by, bz)] = lo;
          b->maxValue[b->index(bx, by, bz)] = hi;
        }
  });
  return b;
}

std::vector<uint8_t> emptyBricks(const BrickGrid& bricks, const TransferFunction& tf, const PreintegrationTable2D* table) {
  std::vector<uint8_t> empty(bricks.minValue.size(), 0);
  for (size_t i = 0; i < empty.size(); ++i) {
    const float lo = bricks.minValue[i], hi = bricks.maxValue[i];
    if (table) {
      const PreintegrationParams& p = table->params();
      const double step = (p.valueMax - p.valueMin) / double(table->resolution() - 1);
      const int i0 = std::clamp(int(std::floor((lo - p.valueMin) / step)), 0, table->resolution() - 1);
      const int i1 = std::clamp(int(std::ceil((hi - p.valueMin) / step)), 0, table->resolution() - 1);
      // Zero over the whole block [i0, i1]^2: its widest segment (i0 -> i1)
      // has zero optical depth exactly when the TF is zero over the range.
      const PreintegratedSample& e = table->entry(i0, i1);
      empty[i] = e.opticalDepth == 0.0f && e.color == vec3(0.0f) && table->entry(i0, i0).opticalDepth == 0.0f &&
                 table->entry(i1, i1).opticalDepth == 0.0f;
    } else {
      empty[i] = tf.maxExtinction(lo, hi) == 0.0;
    }
  }
  return empty;
}

}  // namespace nimbus
