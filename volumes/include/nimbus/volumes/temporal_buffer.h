// Paper 003's temporal buffer (T-Buffer, Sec. 4-5.1; digest
// seed-003-notes.md) for a time-varying volume actor seen by a view that
// stays the same: per pixel, what the actor answered (its segments, for the
// pixel's depth range and merge flag) and the frames that answer holds for,
// [from, until). `until` is the ray's predicted next change: the earliest
// change that counts among the bricks its samples read up to where it
// terminated, the bricks that empty-space skipping passed included (an
// empty brick may fill later). A pixel is cast again only when its frame
// is outside its entry (the first frame under a key stores nothing, so a
// view that changes every frame pays nothing for the buffer); the
// predictor is conservative: it may recast a
// pixel that did not change, never keeps one that did (tested against
// brute force on every pixel).
//
// Bricks are the BrickGrid layout (8^3 cells); each reads the voxels of its
// cells grown by a stencil: a sample's interpolation and gradient
// stencils, plus the step a segment takes into a neighbouring brick
// (digest pitfall 2). BrickTimeline holds, per brick, the frames at which
// any of those voxels change and their [min, max] from then on.
//
// Space leaping (TemporalLeaping, paper 003 Sec. 5.1), with "visible" a
// brick state whose range the classification does not map to nothing
// (bricks.h rangeEmpty; isosurface values included):
//  - SL1 (Box): the ray in the grid; any change counts. The paper's box is
//    one per series; here the bricks that never change never count, which
//    is that box at brick resolution.
//  - SL2 (Intervals): per pixel, once per key, the span from the first to
//    the last brick visible at some frame (a view-dependent preprocess);
//    the cast and the predictor keep to it; any change in it counts.
//  - SL3 (Runtime): at every cast, the span of the bricks visible at this
//    frame or later (so it only shrinks, and lies inside SL2's from the
//    second cast on); only a change visible before or after it counts (a
//    change from nothing to nothing leaves every sample's contribution
//    zero). Each brick's next counted change is searched forward, frame by
//    frame: the paper's "advance the code pointer to the next relevant
//    value", per brick and stateless per pixel.
// Outside a span every brick is empty at every frame the entry can be
// used for, and the samples there contribute exactly nothing, so casting
// the span alone gives the same bits (samples stay on the ray's lattice).
//
// The low-coherence fallback (digest pitfall 1): when a frame recasts at
// least `fallback` of the pixels the buffer answered (and was not a start
// over, which recasts all of them), the buffer steps aside: no lookups, no
// stores, no predictions, every pixel cast. It tries again after
// kProbeFrames frames, or sooner when the fraction of bricks whose change
// comes at a frame falls below half of what it was when it stepped aside
// (Fireball's core freezes: coherence grows). Images do not depend on it,
// only time.
//
// Batch ("Simul", paper 003 Sec. 5.2; `batch`): a pixel cast under a
// still view goes on to compute its answers for the rest of the series at
// once: cast at frame f, predicted change u, cast at u (reading the series
// at u), and so on to the end. The answers after the first wait in the
// entry (storeAhead()) and are taken in turn as the frames come; frames
// after the first under a key then cast nothing. The prediction at a
// later frame is the one the sequential buffer makes there (each brick's
// next counted change searched from that frame: nextChangeAlongAt()), so
// the answers and the casts are the same as frame by frame; only their
// order changes (a ray's voxels are read for all its frames together).
//
// Anything else the answer depends on (the view, the actor's settings and
// placement, the transfer function and its table, the lights, the series;
// a static actor's grid and its version) goes into the key given to
// begin(): another key starts over. A static actor (no series) keeps its
// answers until the key changes.
//
// Threads: begin() on the main thread (the medium's prepare()); lookup(),
// span() and store() from worker threads, each pixel's entry touched by the
// one thread that answers that pixel; the predictor reads only.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/medium.h"
#include "nimbus/volumes/series_store.h"
#include "nimbus/volumes/trle.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {

class BrickTimeline {
 public:
  static constexpr int kBrick = 8;  // cells per brick edge (BrickGrid's)
  // Walks the series forward once (decoding frame 0, then stepping).
  static std::shared_ptr<const BrickTimeline> build(const VolumeSeries& series, int stencil);

  glm::ivec3 count() const { return count_; }
  size_t bricks() const { return offsets_.size() - 1; }
  int stencil() const { return stencil_; }
  size_t frames() const { return frames_; }
  // Brick b's states [begin(b), end(b)): state e holds from frame(e) (the
  // first is frame 0) to the next state's frame, or the series' end.
  uint64_t begin(size_t b) const { return offsets_[b]; }
  uint64_t end(size_t b) const { return offsets_[b + 1]; }
  uint32_t frame(uint64_t e) const { return frame_[e]; }
  // Brick b's state at frame f.
  uint64_t stateAt(size_t b, size_t f) const {
    const auto first = frame_.begin() + ptrdiff_t(offsets_[b]), last = frame_.begin() + ptrdiff_t(offsets_[b + 1]);
    return uint64_t(std::upper_bound(first, last, uint32_t(std::min<size_t>(f, UINT32_MAX))) - frame_.begin()) - 1;
  }
  float lo(uint64_t e) const { return lo_[e]; }
  float hi(uint64_t e) const { return hi_[e]; }
  uint64_t states() const { return frame_.size(); }
  uint64_t bytes() const;
  double buildMilliseconds() const { return buildMs_; }  // the preprocess (paper 003's "PP")

 private:
  glm::ivec3 count_{0};
  int stencil_ = 0;
  size_t frames_ = 0;
  std::vector<uint64_t> offsets_;
  std::vector<uint32_t> frame_;
  std::vector<float> lo_, hi_;
  double buildMs_ = 0.0;
};

// What a T-Buffer frame is made under (begin()).
struct TemporalFrame {
  uint64_t key = 0;  // everything the answers depend on but the frame
  int width = 0, height = 0;
  std::shared_ptr<const VolumeSeries> series;  // null: a static actor (stillViewBuffer), frame 0
  std::shared_ptr<const VolumeGrid> grid;    // a static actor's, held while its entries are
  size_t frame = 0;
  TemporalLeaping leaping = TemporalLeaping::Runtime;
  // True when no sample whose value lies in [lo, hi], nor a segment between
  // two such, contributes; null: every value may (MIP, the bubble model),
  // so every change counts and no span is cut.
  std::function<bool(float lo, float hi)> empty;
  int stencil = 3;         // voxels a brick's samples read beyond its cells (see above)
  float fallback = 0.9f;   // the recast fraction that sets the buffer aside (>= 1: never)
};

class TemporalBuffer {
 public:
  static constexpr int kProbeFrames = 8;  // frames the fallback casts every pixel before trying again
  static constexpr uint32_t kNever = UINT32_MAX;  // a static actor's answers: until the key changes

  // Starts a frame; entries made under another key, view size, series,
  // leaping or emptiness are dropped. The bricks' next counted changes are
  // brought to the frame (forward: only bricks whose change came; backward:
  // all of them).
  void begin(const TemporalFrame& frame);
  size_t frame() const { return frame_; }
  // False on the first frame under a key (nothing to keep yet, and a view
  // that changes every frame should pay nothing) and while the
  // low-coherence fallback has set the buffer aside: cast every pixel,
  // store nothing.
  bool active() const { return mode_ == Mode::Store; }
  bool fellBack() const { return mode_ == Mode::Bypass; }

  // The answer kept for pixel (x, y) when it holds for this frame and was
  // made for the same depth range and merge flag: appended to `out`.
  // An answer made ahead (batch) whose frames have come is taken first.
  bool lookup(int x, int y, bool alone, float tMin, float tMax, std::vector<MediumSegment>& out);
  // The part of the index-space ray o + t d, t in [ta, tb], that a cast of
  // pixel (x, y) needs (see the strategies above; empty when x > y).
  vec2 span(int x, int y, bool alone, float tMin, float tMax, const vec3& o, const vec3& d, float ta, float tb);
  void store(int x, int y, bool alone, float tMin, float tMax, const MediumSegment* segments, size_t count,
             uint32_t until);
  // The earliest counted change (after this frame) of the bricks that the
  // index-space segment o + t d, t in [ta, tb], passes through; the
  // series' frame count when none; kNever for a static actor.
  uint32_t nextChangeAlong(const vec3& o, const vec3& d, float ta, float tb) const;
  // The same at a later frame (batch): each brick's next counted change
  // after `frame`, searched from there.
  uint32_t nextChangeAlongAt(const vec3& o, const vec3& d, float ta, float tb, uint32_t frame) const;
  // The span a cast at `frame` keeps to (as span(), at that frame); the
  // whole [ta, tb] under SL1.
  vec2 spanAt(const vec3& o, const vec3& d, float ta, float tb, uint32_t frame) const;
  // Pixel (x, y)'s answer for the frames [from, until), made ahead of them
  // for the same depth range and merge flag as the answer store() just
  // kept (answers are stored in frame order).
  void storeAhead(int x, int y, bool alone, const MediumSegment* segments, size_t count, uint32_t from, uint32_t until);
  // This frame's answers made ahead.
  uint64_t ahead() const { return ahead_.load(std::memory_order_relaxed); }
  // Batch over a store: the span's changes ahead of the decoded frame (set
  // in prepare(), read by the casts).
  const std::shared_ptr<const SeriesWindow>& window() const { return window_; }
  void setWindow(std::shared_ptr<const SeriesWindow> w) { window_ = std::move(w); }

  // This frame's pixels answered from the buffer and cast again.
  uint64_t reused() const { return reused_.load(std::memory_order_relaxed); }
  uint64_t recast() const { return recast_.load(std::memory_order_relaxed); }
  // Since the buffer was made: frames begun, and those the fallback cast
  // without it; the recast fraction of the last frame it judged.
  uint64_t framesBegun() const { return framesBegun_; }
  uint64_t framesBypassed() const { return framesBypassed_; }
  double lastRecastFraction() const { return lastFraction_; }
  const std::shared_ptr<const BrickTimeline>& timeline() const { return timeline_; }
  // What the entries hold (their kept segments included) and the per-brick
  // state; the timeline is counted by timeline()->bytes(). Main thread,
  // between frames.
  uint64_t bytesHeld() const;

 private:
  struct Entry {
    uint32_t from = 0, until = 0;  // frames the answer holds for; until == 0: none
    float tMin = 0.0f, tMax = 0.0f;
    bool spanSet = false;          // SL2: the span found for this key
    vec2 span{0.0f};
    std::vector<MediumSegment> segments;
    struct Ahead {
      uint32_t from = 0, until = 0;
      std::vector<MediumSegment> segments;
    };
    std::vector<Ahead> ahead;  // batch: the answers for later frames, in order
    size_t next = 0;           // the first of them not yet taken
  };
  Entry& entry(int x, int y, bool alone) { return entries_[(size_t(y) * size_t(view_.width) + size_t(x)) * 2 + (alone ? 1 : 0)]; }
  const Entry& entry(int x, int y, bool alone) const {
    return entries_[(size_t(y) * size_t(view_.width) + size_t(x)) * 2 + (alone ? 1 : 0)];
  }
  bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < view_.width && y < view_.height; }
  void startOver();
  void updateBricks(bool all);
  vec2 visibleSpan(const vec3& o, const vec3& d, float ta, float tb, uint32_t fromFrame) const;

  TemporalFrame view_;
  std::shared_ptr<const SeriesWindow> window_;
  std::shared_ptr<const BrickTimeline> timeline_;
  size_t frame_ = 0;
  std::vector<Entry> entries_;  // (y * width + x) * 2 + alone
  std::vector<uint8_t> emptyState_;      // per timeline state, under this key: 1 when empty
  std::vector<int32_t> lastVisible_;     // per brick: the last frame it is visible at (-1: never)
  std::vector<uint32_t> brickNext_;      // per brick: its next counted change after brickFrame_
  size_t brickFrame_ = SIZE_MAX;
  // The fallback: frames left to cast without the buffer, whether this
  // frame does, and how many frames in a row stored answers under this key.
  enum class Mode : uint8_t { Idle, Store, Bypass };
  Mode mode_ = Mode::Idle;
  int bypassLeft_ = 0;
  double brickFraction_ = 1.0;  // this frame's bricks whose counted change came (of those visible from now on)
  double bypassBricks_ = 1.0;   // ... when the fallback began
  int storedFrames_ = 0;
  size_t lastBegun_ = SIZE_MAX;
  uint64_t framesBegun_ = 0, framesBypassed_ = 0;
  double lastFraction_ = 0.0;
  mutable std::atomic<uint64_t> reused_{0}, recast_{0}, ahead_{0};
};

}  // namespace nimbus
