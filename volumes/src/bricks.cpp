#include "nimbus/volumes/bricks.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace nimbus {

std::shared_ptr<BrickGrid> buildBricks(const VolumeGrid& grid) {
  auto b = std::make_shared<BrickGrid>();
  const glm::ivec3 cells = grid.dims() - 1;
  b->count = (cells + BrickGrid::kCells - 1) / BrickGrid::kCells;
  const size_t n = size_t(b->count.x) * size_t(b->count.y) * size_t(b->count.z);
  b->minValue.assign(n, INFINITY);
  b->maxValue.assign(n, -INFINITY);
  tbb::parallel_for(tbb::blocked_range<int>(0, b->count.z), [&](const tbb::blocked_range<int>& r) {
    for (int bz = r.begin(); bz != r.end(); ++bz)
      for (int by = 0; by < b->count.y; ++by)
        for (int bx = 0; bx < b->count.x; ++bx) {
          float lo = INFINITY, hi = -INFINITY;
          const glm::ivec3 v0 = glm::ivec3(bx, by, bz) * BrickGrid::kCells;
          const glm::ivec3 v1 = glm::min(v0 + BrickGrid::kCells, grid.dims() - 1);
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

int MipCodes::intervalOf(float v) const {
  if (v < low) return 0;
  if (v >= high) return 15;
  const int c = 1 + int((v - low) / (high - low) * 14.0f);
  return std::clamp(c, 1, 14);
}

float MipCodes::intervalLow(int c) const {
  if (c <= 0) return -INFINITY;
  if (c >= 15) return high;
  return low + (high - low) * float(c - 1) / 14.0f;
}

float MipCodes::intervalHigh(int c) const {
  if (c >= 15) return INFINITY;
  if (c <= 0) return low;
  return low + (high - low) * float(c) / 14.0f;
}

std::shared_ptr<MipCodes> buildMipCodes(const VolumeGrid& grid, float low, float high) {
  auto m = std::make_shared<MipCodes>();
  m->cells = grid.dims() - 1;
  m->low = low;
  m->high = high > low ? high : low + 1.0f;
  m->code.assign(size_t(m->cells.x) * size_t(m->cells.y) * size_t(m->cells.z), 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, m->cells.z), [&](const tbb::blocked_range<int>& r) {
    for (int z = r.begin(); z != r.end(); ++z)
      for (int y = 0; y < m->cells.y; ++y)
        for (int x = 0; x < m->cells.x; ++x) {
          float lo = INFINITY, hi = -INFINITY;
          for (int c = 0; c < 8; ++c) {
            const float v = grid.at(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1));
            lo = std::min(lo, v);
            hi = std::max(hi, v);
          }
          m->code[m->index(x, y, z)] = uint8_t((m->intervalOf(lo) << 4) | m->intervalOf(hi));
        }
  });
  return m;
}

}  // namespace nimbus
