// Paper 003's temporal buffer (T-Buffer, Sec. 4-5.1) for a time-varying
// volume actor seen by a view that stays the same: per pixel, what the
// actor answered (its segments, for the pixel's depth range and merge
// flag) and the frames that answer holds for, [from, until). `until` is
// the ray's predicted next change: the earliest next change of any voxel
// the ray's samples, and their interpolation and gradient stencils, could
// read up to where it terminated (digest pitfall 2), taken per brick of
// 8^3 voxels grown by 2 voxels on each side, including the bricks that
// empty-space skipping passed over (an empty brick may fill later). A
// pixel is cast again only when its frame is outside its entry; the
// predictor is conservative: it may recast a pixel that did not change,
// never keeps one that did (tested against brute force on every pixel).
//
// Anything else the answer depends on (the view, the actor's settings and
// placement, the transfer function and its table, the lights, the series)
// goes into the key given to begin(): another key starts over.
//
// Threads: begin() on the main thread (the medium's prepare()); lookup()
// and store() from worker threads, each pixel's entry touched by the one
// thread that answers that pixel.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/medium.h"
#include "nimbus/volumes/trle.h"

namespace nimbus {

class TemporalBuffer {
 public:
  static constexpr int kBrick = 8;    // voxels per brick edge
  static constexpr int kStencil = 2;  // voxels a sample may read beyond its cell (central differences)

  // Starts the frame `frame` of `series` under `key`; entries made under
  // another key (or view size) are dropped. The bricks' next changes are
  // brought to `frame` (forward: only bricks whose change came; backward:
  // all of them).
  void begin(uint64_t key, int width, int height, std::shared_ptr<const TrleSeries> series, size_t frame);
  size_t frame() const { return frame_; }

  // The answer kept for pixel (x, y) when it holds for this frame and was
  // made for the same depth range and merge flag: appended to `out`.
  bool lookup(int x, int y, bool alone, float tMin, float tMax, std::vector<MediumSegment>& out) const;
  void store(int x, int y, bool alone, float tMin, float tMax, const MediumSegment* segments, size_t count,
             uint32_t until);
  // The earliest next change (after this frame) of the bricks that the
  // index-space segment o + t d, t in [ta, tb], passes through; the
  // series' frame count when none changes.
  uint32_t nextChangeAlong(const vec3& o, const vec3& d, float ta, float tb) const;

  // This frame's pixels answered from the buffer and cast again.
  uint64_t reused() const { return reused_.load(std::memory_order_relaxed); }
  uint64_t recast() const { return recast_.load(std::memory_order_relaxed); }

 private:
  struct Entry {
    uint32_t from = 0, until = 0;  // frames the answer holds for; until == 0: none
    float tMin = 0.0f, tMax = 0.0f;
    std::vector<MediumSegment> segments;
  };
  void updateBricks(bool all);
  uint32_t brickNext(const glm::ivec3& b) const;

  uint64_t key_ = 0;
  int width_ = 0, height_ = 0;
  std::shared_ptr<const TrleSeries> series_;
  size_t frame_ = 0;
  std::vector<Entry> entries_;  // (y * width + x) * 2 + alone
  glm::ivec3 bricks_{0};
  std::vector<uint32_t> brickNext_;  // per brick: the earliest next change after brickFrame_ of its grown voxels
  size_t brickFrame_ = SIZE_MAX;
  mutable std::atomic<uint64_t> reused_{0}, recast_{0};
};

}  // namespace nimbus
