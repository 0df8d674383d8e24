#include "nimbus/volumes/temporal_buffer.h"

#include <algorithm>
#include <cmath>

#include "nimbus/engine/parallel.h"

namespace nimbus {

void TemporalBuffer::begin(uint64_t key, int width, int height, std::shared_ptr<const TrleSeries> series, size_t frame) {
  if (key != key_ || width != width_ || height != height_ || series != series_) {
    key_ = key;
    width_ = width;
    height_ = height;
    series_ = std::move(series);
    entries_.assign(size_t(std::max(width, 0)) * size_t(std::max(height, 0)) * 2, Entry{});
    const glm::ivec3 d = series_->dims();
    bricks_ = (d - 1 + kBrick - 1) / kBrick;  // cells [8b, 8b + 8) of the (dims - 1) cells
    bricks_ = glm::max(bricks_, glm::ivec3(1));
    brickNext_.assign(size_t(bricks_.x) * size_t(bricks_.y) * size_t(bricks_.z), 0);
    brickFrame_ = SIZE_MAX;
  }
  const bool all = brickFrame_ == SIZE_MAX || frame < brickFrame_;
  frame_ = frame;
  if (frame_ != brickFrame_) updateBricks(all);
  brickFrame_ = frame_;
  reused_.store(0, std::memory_order_relaxed);
  recast_.store(0, std::memory_order_relaxed);
}

// A brick's next change after frame_: the minimum over its voxels grown by
// the stencil. Going forward, a brick whose next change is still ahead
// keeps it (none of its voxels changed, so each next change stands).
void TemporalBuffer::updateBricks(bool all) {
  const TrleSeries& s = *series_;
  const glm::ivec3 d = s.dims();
  parallelFor(0, bricks_.z, 1, [&](IndexRange r) {
    for (int bz = r.lo; bz < r.hi; ++bz)
      for (int by = 0; by < bricks_.y; ++by)
        for (int bx = 0; bx < bricks_.x; ++bx) {
          uint32_t& next = brickNext_[(size_t(bz) * size_t(bricks_.y) + size_t(by)) * size_t(bricks_.x) + size_t(bx)];
          if (!all && next > frame_) continue;
          const glm::ivec3 b(bx, by, bz);
          const glm::ivec3 lo = glm::max(b * kBrick - kStencil, glm::ivec3(0));
          const glm::ivec3 hi = glm::min(b * kBrick + kBrick + kStencil, d - 1);
          size_t best = s.frames();
          for (int z = lo.z; z <= hi.z; ++z)
            for (int y = lo.y; y <= hi.y; ++y)
              for (int x = lo.x; x <= hi.x; ++x) {
                const size_t v = (size_t(z) * size_t(d.y) + size_t(y)) * size_t(d.x) + size_t(x);
                best = std::min(best, s.nextChange(v, frame_));
              }
          next = uint32_t(best);
        }
  });
}

uint32_t TemporalBuffer::brickNext(const glm::ivec3& b) const {
  return brickNext_[(size_t(b.z) * size_t(bricks_.y) + size_t(b.y)) * size_t(bricks_.x) + size_t(b.x)];
}

uint32_t TemporalBuffer::nextChangeAlong(const vec3& o, const vec3& d, float ta, float tb) const {
  uint32_t best = uint32_t(series_->frames());
  if (!(tb >= ta)) return best;
  // A 3D DDA over the bricks (Amanatides and Woo) from ta to tb.
  const vec3 p = (o + ta * d) / float(kBrick);
  const vec3 q = d / float(kBrick);
  glm::ivec3 cell = glm::clamp(glm::ivec3(glm::floor(p)), glm::ivec3(0), bricks_ - 1);
  glm::ivec3 step;
  vec3 tNext, tDelta;
  for (int a = 0; a < 3; ++a) {
    if (q[a] > 0.0f) {
      step[a] = 1;
      tNext[a] = ta + (float(cell[a] + 1) - p[a]) / q[a];
      tDelta[a] = 1.0f / q[a];
    } else if (q[a] < 0.0f) {
      step[a] = -1;
      tNext[a] = ta + (float(cell[a]) - p[a]) / q[a];
      tDelta[a] = -1.0f / q[a];
    } else {
      step[a] = 0;
      tNext[a] = INFINITY;
      tDelta[a] = INFINITY;
    }
  }
  const int limit = bricks_.x + bricks_.y + bricks_.z + 3;
  for (int i = 0; i < limit; ++i) {
    best = std::min(best, brickNext(cell));
    int axis = 0;
    if (tNext[1] < tNext[axis]) axis = 1;
    if (tNext[2] < tNext[axis]) axis = 2;
    if (!(tNext[axis] <= tb)) break;
    cell[axis] += step[axis];
    if (cell[axis] < 0 || cell[axis] >= bricks_[axis]) break;
    tNext[axis] += tDelta[axis];
  }
  return best;
}

bool TemporalBuffer::lookup(int x, int y, bool alone, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return false;
  const Entry& e = entries_[(size_t(y) * size_t(width_) + size_t(x)) * 2 + (alone ? 1 : 0)];
  if (!(e.until > frame_ && e.from <= frame_ && e.tMin == tMin && e.tMax == tMax)) return false;
  out.insert(out.end(), e.segments.begin(), e.segments.end());
  reused_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

void TemporalBuffer::store(int x, int y, bool alone, float tMin, float tMax, const MediumSegment* segments, size_t count,
                           uint32_t until) {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return;
  Entry& e = entries_[(size_t(y) * size_t(width_) + size_t(x)) * 2 + (alone ? 1 : 0)];
  e.from = uint32_t(frame_);
  e.until = until;
  e.tMin = tMin;
  e.tMax = tMax;
  e.segments.assign(segments, segments + count);
  recast_.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace nimbus
