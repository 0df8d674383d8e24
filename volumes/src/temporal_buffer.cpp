#include "nimbus/volumes/temporal_buffer.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

constexpr int kBrick = BrickTimeline::kBrick;

// Visits the bricks (of `count`, 8 index units a side) that the segment
// o + t d, t in [ta, tb], passes through, front to back (a 3D DDA,
// Amanatides and Woo): visit(brick index, t entering, t leaving) returns
// false to stop.
template <class Visit>
void walkBricks(const glm::ivec3& count, const vec3& o, const vec3& d, float ta, float tb, Visit&& visit) {
  if (!(tb >= ta)) return;
  const vec3 p = (o + ta * d) / float(kBrick);
  const vec3 q = d / float(kBrick);
  glm::ivec3 cell = glm::clamp(glm::ivec3(glm::floor(p)), glm::ivec3(0), count - 1);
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
  const int limit = count.x + count.y + count.z + 3;
  float t = ta;
  for (int i = 0; i < limit; ++i) {
    int axis = 0;
    if (tNext[1] < tNext[axis]) axis = 1;
    if (tNext[2] < tNext[axis]) axis = 2;
    const float tExit = std::min(tNext[axis], tb);
    const size_t b = (size_t(cell.z) * size_t(count.y) + size_t(cell.y)) * size_t(count.x) + size_t(cell.x);
    if (!visit(b, t, tExit)) return;
    if (!(tNext[axis] <= tb)) return;
    cell[axis] += step[axis];
    if (cell[axis] < 0 || cell[axis] >= count[axis]) return;
    t = tNext[axis];
    tNext[axis] += tDelta[axis];
  }
}

}  // namespace

// ------------------------------------------------------------------ timeline

std::shared_ptr<const BrickTimeline> BrickTimeline::build(const VolumeSeries& series, int stencil) {
  const auto start = std::chrono::steady_clock::now();
  auto out = std::make_shared<BrickTimeline>();
  BrickTimeline& t = *out;
  const glm::ivec3 d = series.dims();
  t.count_ = glm::max((d - 1 + kBrick - 1) / kBrick, glm::ivec3(1));  // cells [8b, 8b + 8) of the dims - 1 cells
  t.stencil_ = stencil;
  t.frames_ = series.frames();
  const size_t n = size_t(t.count_.x) * size_t(t.count_.y) * size_t(t.count_.z);
  std::shared_ptr<VolumeGrid> grid = series.decode(0);
  if (!grid) return nullptr;
  const std::vector<float>& v = grid->values();
  auto range = [&](size_t b, float& lo, float& hi) {
    const glm::ivec3 c(int(b % size_t(t.count_.x)), int(b / size_t(t.count_.x) % size_t(t.count_.y)),
                       int(b / (size_t(t.count_.x) * size_t(t.count_.y))));
    const glm::ivec3 a = glm::max(c * kBrick - stencil, glm::ivec3(0));
    const glm::ivec3 z = glm::min(c * kBrick + kBrick + stencil, d - 1);
    lo = INFINITY;
    hi = -INFINITY;
    for (int k = a.z; k <= z.z; ++k)
      for (int j = a.y; j <= z.y; ++j) {
        const float* row = &v[grid->index(0, j, k)];
        for (int i = a.x; i <= z.x; ++i) lo = std::min(lo, row[i]), hi = std::max(hi, row[i]);
      }
  };
  // The states, frame by frame (frame 0: every brick; then the bricks whose
  // grown voxels a frame changes), then sorted by brick (stable: by frame).
  struct State {
    uint32_t brick, frame;
    float lo, hi;
  };
  std::vector<State> states(n);
  parallelFor(0, int(n), 64, [&](IndexRange r) {
    for (int b = r.lo; b < r.hi; ++b) {
      states[size_t(b)] = State{uint32_t(b), 0, 0.0f, 0.0f};
      range(size_t(b), states[size_t(b)].lo, states[size_t(b)].hi);
    }
  });
  std::vector<uint32_t> stamp(n, 0), dirty, voxels;
  for (size_t f = 1; f < series.frames(); ++f) {
    voxels.clear();
    series.stepTo(f, *grid, &voxels);
    const size_t changed = voxels.size();
    dirty.clear();
    for (size_t i = 0; i < changed; ++i) {
      const size_t vi = voxels[i];
      const glm::ivec3 p(int(vi % size_t(d.x)), int(vi / size_t(d.x) % size_t(d.y)), int(vi / (size_t(d.x) * size_t(d.y))));
      // Bricks b with 8b - stencil <= p <= 8b + 8 + stencil.
      const glm::ivec3 lo = glm::max((p - kBrick - stencil + kBrick - 1) / kBrick, glm::ivec3(0));
      const glm::ivec3 hi = glm::min((p + stencil) / kBrick, t.count_ - 1);
      for (int z = lo.z; z <= hi.z; ++z)
        for (int y = lo.y; y <= hi.y; ++y)
          for (int x = lo.x; x <= hi.x; ++x) {
            const size_t b = (size_t(z) * size_t(t.count_.y) + size_t(y)) * size_t(t.count_.x) + size_t(x);
            if (stamp[b] != f) stamp[b] = uint32_t(f), dirty.push_back(uint32_t(b));
          }
    }
    std::sort(dirty.begin(), dirty.end());
    const size_t first = states.size();
    states.resize(first + dirty.size());
    parallelFor(0, int(dirty.size()), 16, [&](IndexRange r) {
      for (int i = r.lo; i < r.hi; ++i) {
        State& s = states[first + size_t(i)];
        s = State{dirty[size_t(i)], uint32_t(f), 0.0f, 0.0f};
        range(dirty[size_t(i)], s.lo, s.hi);
      }
    });
  }
  t.offsets_.assign(n + 1, 0);
  for (const State& s : states) ++t.offsets_[s.brick + 1];
  for (size_t b = 0; b < n; ++b) t.offsets_[b + 1] += t.offsets_[b];
  t.frame_.resize(states.size());
  t.lo_.resize(states.size());
  t.hi_.resize(states.size());
  std::vector<uint64_t> at(t.offsets_.begin(), t.offsets_.end() - 1);
  for (const State& s : states) {  // in frame order, so each brick's states are by frame
    const uint64_t e = at[s.brick]++;
    t.frame_[e] = s.frame;
    t.lo_[e] = s.lo;
    t.hi_[e] = s.hi;
  }
  t.buildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return out;
}

uint64_t BrickTimeline::bytes() const {
  return offsets_.size() * sizeof(uint64_t) + frame_.size() * sizeof(uint32_t) + (lo_.size() + hi_.size()) * sizeof(float);
}

// ------------------------------------------------------------------ buffer

void TemporalBuffer::begin(const TemporalFrame& f) {
  // No series: a static actor (nothing changes, answers hold while the key does).
  const bool sameSeries = f.series == view_.series && f.stencil == view_.stencil && (timeline_ || !f.series) &&
                          framesBegun_ > 0;
  const bool startsOver = !sameSeries || f.key != view_.key || f.width != view_.width || f.height != view_.height ||
                          f.leaping != view_.leaping || bool(f.empty) != bool(view_.empty);
  const size_t previous = lastBegun_;
  view_ = f;
  if (!sameSeries) {
    timeline_ = f.series ? BrickTimeline::build(*f.series, f.stencil) : nullptr;
    window_.reset();  // a batch window belongs to the series it was read from
  }
  frame_ = f.frame;
  if (startsOver) startOver();

  // The fallback (see the header): judge the frame before, when it stored
  // answers and was not the first to since a start over or a bypass.
  const bool newFrame = startsOver || frame_ != previous;
  if (newFrame && mode_ == Mode::Store && storedFrames_ >= 2 && reused() + recast() > 0) {
    lastFraction_ = double(recast()) / double(reused() + recast());
    if (f.fallback < 1.0f && lastFraction_ >= double(f.fallback)) {
      bypassLeft_ = kProbeFrames;
      bypassBricks_ = brickFraction_;  // the change that made it fall back
    }
  }
  if (timeline_ && frame_ != brickFrame_) {
    updateBricks(brickFrame_ == SIZE_MAX || frame_ < brickFrame_);
    brickFrame_ = frame_;
  }
  if (newFrame) {
    if (startsOver) {
      // The first frame under a key stores nothing: a view that changes
      // every frame (a flythrough) pays nothing for the buffer.
      mode_ = Mode::Idle;
      storedFrames_ = 0;
    } else if (bypassLeft_ > 0 && brickFraction_ >= 0.5 * bypassBricks_) {
      // Cast without the buffer while the bricks change as much as when it
      // fell back (at least half as many), for at most kProbeFrames frames.
      mode_ = Mode::Bypass;
      --bypassLeft_;
      storedFrames_ = 0;
      ++framesBypassed_;
    } else {
      mode_ = Mode::Store;
      bypassLeft_ = 0;
      ++storedFrames_;
    }
    ++framesBegun_;
    lastBegun_ = frame_;
  } else if (mode_ == Mode::Idle) {
    mode_ = Mode::Store;  // the same frame again (another sample of it, a second view of a still scene)
    ++storedFrames_;
  }
  reused_.store(0, std::memory_order_relaxed);
  recast_.store(0, std::memory_order_relaxed);
  ahead_.store(0, std::memory_order_relaxed);
}

void TemporalBuffer::startOver() {
  entries_.assign(size_t(std::max(view_.width, 0)) * size_t(std::max(view_.height, 0)) * 2, Entry{});
  storedFrames_ = 0;
  bypassLeft_ = 0;
  brickFrame_ = SIZE_MAX;
  if (!timeline_) {  // a static actor: no bricks to follow
    emptyState_.clear();
    lastVisible_.clear();
    brickNext_.clear();
    return;
  }
  const BrickTimeline& t = *timeline_;
  const size_t n = t.bricks();
  emptyState_.assign(t.states(), 0);
  lastVisible_.assign(n, int32_t(t.frames()) - 1);
  brickNext_.assign(n, 0);
  if (!view_.empty) return;  // everything is visible at every frame
  parallelFor(0, int(n), 64, [&](IndexRange r) {
    for (int b = r.lo; b < r.hi; ++b) {
      int32_t last = -1;
      for (uint64_t e = t.begin(size_t(b)); e < t.end(size_t(b)); ++e) {
        emptyState_[e] = view_.empty(t.lo(e), t.hi(e));
        if (!emptyState_[e]) last = int32_t(e + 1 < t.end(size_t(b)) ? t.frame(e + 1) - 1 : t.frames() - 1);
      }
      lastVisible_[size_t(b)] = last;
    }
  });
}

// A brick's next counted change after frame_. Going forward, a brick whose
// next change is still ahead keeps it (nothing that counts came between).
void TemporalBuffer::updateBricks(bool all) {
  const BrickTimeline& t = *timeline_;
  const bool visibleOnly = view_.leaping == TemporalLeaping::Runtime;
  std::atomic<uint64_t> changed{0}, visible{0};
  parallelFor(0, int(t.bricks()), 256, [&](IndexRange r) {
    uint64_t c = 0, v = 0;
    for (int bi = r.lo; bi < r.hi; ++bi) {
      const size_t b = size_t(bi);
      v += lastVisible_[b] >= int32_t(frame_);
      uint32_t& next = brickNext_[b];
      if (!all && next > frame_) continue;
      ++c;
      uint64_t e = t.stateAt(b, frame_) + 1;
      if (visibleOnly)  // SL3: a change from nothing to nothing does not count
        while (e < t.end(b) && emptyState_[e - 1] && emptyState_[e]) ++e;
      next = e < t.end(b) ? t.frame(e) : uint32_t(t.frames());
    }
    changed.fetch_add(c, std::memory_order_relaxed);
    visible.fetch_add(v, std::memory_order_relaxed);
  });
  // The bricks whose counted change came, among those visible from now on.
  brickFraction_ = all ? 1.0 : double(changed.load()) / double(std::max<uint64_t>(visible.load(), 1));
}

vec2 TemporalBuffer::visibleSpan(const vec3& o, const vec3& d, float ta, float tb, uint32_t fromFrame) const {
  vec2 s(1.0f, 0.0f);  // empty
  bool found = false;
  walkBricks(timeline_->count(), o, d, ta, tb, [&](size_t b, float enter, float exit) {
    if (lastVisible_[b] >= int32_t(fromFrame)) {
      if (!found) s.x = enter, found = true;
      s.y = exit;
    }
    return true;
  });
  return s;
}

vec2 TemporalBuffer::span(int x, int y, bool alone, float tMin, float tMax, const vec3& o, const vec3& d, float ta,
                          float tb) {
  if (!timeline_ || !view_.empty || view_.leaping == TemporalLeaping::Box || !inside(x, y)) return vec2(ta, tb);
  if (view_.leaping == TemporalLeaping::Runtime) return visibleSpan(o, d, ta, tb, uint32_t(frame_));
  Entry& e = entry(x, y, alone);  // SL2: once per key
  if (!(e.spanSet && e.tMin == tMin && e.tMax == tMax)) {
    e.span = visibleSpan(o, d, ta, tb, 0);
    e.spanSet = true;
    e.until = 0;  // what it held was for another depth range
    e.ahead.clear();
    e.next = 0;
    e.tMin = tMin;
    e.tMax = tMax;
  }
  return e.span;
}

uint32_t TemporalBuffer::nextChangeAlong(const vec3& o, const vec3& d, float ta, float tb) const {
  if (!timeline_) return kNever;
  uint32_t best = uint32_t(timeline_->frames());
  walkBricks(timeline_->count(), o, d, ta, tb, [&](size_t b, float, float) {
    best = std::min(best, brickNext_[b]);
    return best > frame_ + 1;  // nothing comes sooner than the next frame
  });
  return best;
}

uint32_t TemporalBuffer::nextChangeAlongAt(const vec3& o, const vec3& d, float ta, float tb, uint32_t frame) const {
  if (!timeline_) return kNever;
  const BrickTimeline& t = *timeline_;
  const bool visibleOnly = view_.leaping == TemporalLeaping::Runtime;
  uint32_t best = uint32_t(t.frames());
  walkBricks(t.count(), o, d, ta, tb, [&](size_t b, float, float) {
    uint64_t e = t.stateAt(b, frame) + 1;  // as updateBricks, from `frame`
    if (visibleOnly)
      while (e < t.end(b) && emptyState_[e - 1] && emptyState_[e]) ++e;
    best = std::min(best, e < t.end(b) ? t.frame(e) : uint32_t(t.frames()));
    return best > frame + 1;
  });
  return best;
}

vec2 TemporalBuffer::spanAt(const vec3& o, const vec3& d, float ta, float tb, uint32_t frame) const {
  if (!timeline_ || !view_.empty || view_.leaping == TemporalLeaping::Box) return vec2(ta, tb);
  return visibleSpan(o, d, ta, tb, view_.leaping == TemporalLeaping::Runtime ? frame : 0);
}

void TemporalBuffer::storeAhead(int x, int y, bool alone, const MediumSegment* segments, size_t count, uint32_t from,
                                uint32_t until) {
  if (mode_ != Mode::Store || !inside(x, y)) return;
  Entry& e = entry(x, y, alone);
  e.ahead.push_back(Entry::Ahead{from, until, std::vector<MediumSegment>(segments, segments + count)});
  ahead_.fetch_add(1, std::memory_order_relaxed);
}

uint64_t TemporalBuffer::bytesHeld() const {
  uint64_t bytes = entries_.capacity() * sizeof(Entry) + emptyState_.capacity() + lastVisible_.capacity() * sizeof(int32_t) +
                   brickNext_.capacity() * sizeof(uint32_t) + (window_ ? window_->bytes() : 0);
  for (const Entry& e : entries_) {
    bytes += e.segments.capacity() * sizeof(MediumSegment) + e.ahead.capacity() * sizeof(Entry::Ahead);
    for (const Entry::Ahead& a : e.ahead) bytes += a.segments.capacity() * sizeof(MediumSegment);
  }
  return bytes;
}

bool TemporalBuffer::lookup(int x, int y, bool alone, float tMin, float tMax, std::vector<MediumSegment>& out) {
  if (mode_ != Mode::Store || !inside(x, y)) return false;
  Entry& e = entry(x, y, alone);
  if (!(e.tMin == tMin && e.tMax == tMax)) return false;
  if (!(e.until > frame_ && e.from <= frame_)) {
    // Batch: the answer made ahead for this frame becomes the entry's.
    while (e.next < e.ahead.size() && e.ahead[e.next].until <= frame_) ++e.next;
    if (e.next == e.ahead.size() || e.ahead[e.next].from > frame_) return false;
    Entry::Ahead& a = e.ahead[e.next++];
    e.from = a.from;
    e.until = a.until;
    e.segments.swap(a.segments);
    if (e.next == e.ahead.size()) e.ahead.clear(), e.next = 0;
  }
  out.insert(out.end(), e.segments.begin(), e.segments.end());
  reused_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

void TemporalBuffer::store(int x, int y, bool alone, float tMin, float tMax, const MediumSegment* segments, size_t count,
                           uint32_t until) {
  if (mode_ != Mode::Store || !inside(x, y)) return;
  Entry& e = entry(x, y, alone);
  e.from = uint32_t(frame_);
  e.until = until;
  e.tMin = tMin;
  e.tMax = tMax;
  e.segments.assign(segments, segments + count);
  e.ahead.clear();
  e.next = 0;
  recast_.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace nimbus
