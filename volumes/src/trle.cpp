#include "nimbus/volumes/trle.h"

#include <algorithm>
#include <cmath>

#include "nimbus/engine/memory_budget.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {

namespace {

glm::ivec3 voxelOf(size_t v, const glm::ivec3& dims) {
  const size_t sx = size_t(dims.x), sxy = sx * size_t(dims.y);
  return glm::ivec3(int(v % sx), int((v / sx) % size_t(dims.y)), int(v / sxy));
}

GridBox withVoxel(GridBox b, const glm::ivec3& p) {
  if (b.empty()) return GridBox{p, p};
  return GridBox{glm::min(b.lo, p), glm::max(b.hi, p)};
}

}  // namespace

uint64_t bytesOfVoxelType(VoxelType t) {
  switch (t) {
    case VoxelType::UInt8: return 1;
    case VoxelType::UInt16:
    case VoxelType::Int16: return 2;
    case VoxelType::Float32: return 4;
  }
  return 4;
}

std::shared_ptr<VolumeGrid> VolumeSeries::decode(size_t f) const {
  Result<std::shared_ptr<VolumeGrid>> g = VolumeGrid::create(dims_, spacing_, type_, "series frame " + std::to_string(f));
  if (!g) return nullptr;
  decode(f, **g);
  return *g;
}

uint64_t VolumeSeries::rawBytes() const { return uint64_t(voxelCount()) * frames_ * bytesOfVoxelType(type_); }

// ------------------------------------------------------------------ builder

TrleSeries::Builder::Builder(const VolumeGrid& first, TrleParams params)
    : params_(params), dims_(first.dims()), spacing_(first.spacing()), type_(first.sourceType()) {
  first_.resize(first.voxelCount());
  for (size_t v = 0; v < first_.size(); ++v) first_[v] = canonical(first.values()[v]);
  current_ = first_;
  for (size_t v = 0; v < first_.size(); ++v) {
    min_ = std::min(min_, first_[v]);
    max_ = std::max(max_, first_[v]);
    if (!params_.emptyUpTo || first_[v] > *params_.emptyUpTo) nonEmpty_ = withVoxel(nonEmpty_, voxelOf(v, dims_));
  }
  frames_ = 1;
}

float TrleSeries::Builder::canonical(float v) const {
  return params_.emptyUpTo && v <= *params_.emptyUpTo ? params_.emptyValue : v;
}

Status TrleSeries::Builder::append(const VolumeGrid& frame, const std::string& where) {
  const std::string at = where.empty() ? "frame " + std::to_string(frames_) : where;
  if (frame.dims() != dims_)
    return Error(at, "", "frame " + std::to_string(frames_) + " is " + std::to_string(frame.dims().x) + "x" +
                             std::to_string(frame.dims().y) + "x" + std::to_string(frame.dims().z) +
                             ", the series' first frame " + std::to_string(dims_.x) + "x" + std::to_string(dims_.y) +
                             "x" + std::to_string(dims_.z));
  if (frame.spacing() != spacing_) return Error(at, "", "frame " + std::to_string(frames_) + " has another voxel spacing than the first");
  if (frame.sourceType() != type_)
    return Error(at, "", std::string("frame ") + std::to_string(frames_) + " holds " + voxelTypeName(frame.sourceType()) +
                             " voxels, the first frame " + voxelTypeName(type_));
  // What changes at this frame (the canonical values differ).
  const size_t before = changes_.size();
  std::vector<uint32_t> changed;
  std::vector<float> values;
  for (size_t v = 0; v < current_.size(); ++v) {
    const float c = canonical(frame.values()[v]);
    if (c != current_[v]) changed.push_back(uint32_t(v)), values.push_back(c);
  }
  const uint64_t codes = uint64_t(first_.size()) + uint64_t(before) + changed.size();
  if (codes > kMaxCodes)
    return Error(at, "", "the series would need more than 2^32 codes (voxels x runs): too large to hold in memory");
  // What the finished encoding holds per code: a value, an end, a change entry.
  if (Status fits = checkMemory({codes, 3 * sizeof(uint32_t)}, "the series' encoding", at); !fits) return fits;
  changeStart_.push_back(before);
  for (size_t i = 0; i < changed.size(); ++i) {
    const size_t v = changed[i];
    current_[v] = values[i];
    min_ = std::min(min_, values[i]);
    max_ = std::max(max_, values[i]);
    if (!params_.emptyUpTo || values[i] > *params_.emptyUpTo) nonEmpty_ = withVoxel(nonEmpty_, voxelOf(v, dims_));
  }
  changes_.insert(changes_.end(), changed.begin(), changed.end());
  changeValues_.insert(changeValues_.end(), values.begin(), values.end());
  ++frames_;
  return Ok{};
}

std::shared_ptr<const TrleSeries> TrleSeries::Builder::finish() {
  auto s = std::make_shared<TrleSeries>();
  s->params_ = params_;
  s->dims_ = dims_;
  s->spacing_ = spacing_;
  s->type_ = type_;
  s->frames_ = frames_;
  s->nonEmpty_ = nonEmpty_;
  s->min_ = min_;
  s->max_ = max_;
  const size_t n = first_.size();
  // Codes per voxel: one, plus one per change; then the codes in order.
  s->offsets_.assign(n + 1, 0);
  for (uint32_t v : changes_) ++s->offsets_[v + 1];
  for (size_t v = 0; v < n; ++v) s->offsets_[v + 1] += s->offsets_[v] + 1;
  s->values_.resize(s->offsets_[n]);
  s->ends_.resize(s->offsets_[n]);
  std::vector<uint32_t> next(s->offsets_.begin(), s->offsets_.end() - 1);  // each voxel's code being written
  for (size_t v = 0; v < n; ++v) s->values_[next[v]] = first_[v];
  changeStart_.push_back(changes_.size());
  s->changeStart_.assign(2, 0);  // frame 0 has no changes (it is the start)
  for (size_t f = 1; f < frames_; ++f) {
    for (uint64_t i = changeStart_[f - 1]; i < changeStart_[f]; ++i) {
      const uint32_t v = changes_[i];
      s->ends_[next[v]] = uint32_t(f);  // the code before ends here
      s->values_[++next[v]] = changeValues_[i];
    }
    s->changeStart_.push_back(changeStart_[f]);
  }
  for (size_t v = 0; v < n; ++v) s->ends_[next[v]] = uint32_t(frames_);
  s->changes_ = std::move(changes_);
  first_ = {}, current_ = {}, changes_ = {}, changeValues_ = {}, changeStart_ = {};
  frames_ = 0;
  return s;
}

// ------------------------------------------------------------------ lookups

float TrleSeries::value(size_t v, size_t f) const {
  const uint32_t* b = ends_.data() + offsets_[v];
  const uint32_t* e = ends_.data() + offsets_[v + 1];
  const uint32_t* it = std::upper_bound(b, e - 1, uint32_t(std::min(f, frames_ - 1)));  // the first code ending after f
  return values_[size_t(it - ends_.data())];
}

size_t TrleSeries::nextChange(size_t v, size_t f) const {
  const uint32_t* b = ends_.data() + offsets_[v];
  const uint32_t* e = ends_.data() + offsets_[v + 1];
  return *std::upper_bound(b, e - 1, uint32_t(std::min(f, frames_ - 1)));
}

void TrleSeries::decode(size_t f, VolumeGrid& grid) const {
  std::vector<float>& out = grid.values();
  const size_t slice = size_t(dims_.x) * size_t(dims_.y);
  parallelFor(0, dims_.z, 1, [&](IndexRange r) {
    for (size_t v = size_t(r.lo) * slice; v < size_t(r.hi) * slice; ++v) out[v] = value(v, f);
  });
  grid.finalize();
}

const uint32_t* TrleSeries::changesAt(size_t f, size_t& count) const {
  if (f == 0 || f >= frames_) {
    count = 0;
    return changes_.data();
  }
  count = size_t(changeStart_[f + 1] - changeStart_[f]);
  return changes_.data() + changeStart_[f];
}

GridBox TrleSeries::stepTo(size_t f, VolumeGrid& grid, std::vector<uint32_t>* changed) const {
  size_t count = 0;
  const uint32_t* v = changesAt(f, count);
  if (changed) changed->insert(changed->end(), v, v + count);
  GridBox box;
  for (size_t i = 0; i < count; ++i) {
    grid.values()[v[i]] = value(v[i], f);
    box = withVoxel(box, voxelOf(v[i], dims_));
  }
  return box;
}

// ------------------------------------------------------------------ sizes

uint64_t TrleSeries::paperBytes() const {
  return uint64_t(voxelCount()) + codes() * (bytesOfVoxelType(type_) + 1);
}

uint64_t TrleSeries::bytesHeld() const {
  return offsets_.size() * sizeof(uint32_t) + values_.size() * sizeof(float) + ends_.size() * sizeof(uint32_t) +
         changes_.size() * sizeof(uint32_t) + changeStart_.size() * sizeof(uint64_t);
}

// ------------------------------------------------------------------ playback

SeriesPlayer::SeriesPlayer(std::shared_ptr<const VolumeSeries> series, double framesPerSecond, bool loop)
    : series_(std::move(series)), grid_(series_->decode(0)), rate_(framesPerSecond), loop_(loop) {}

size_t SeriesPlayer::frameAt(double seconds) const {
  const size_t n = series_->frames();
  if (!(seconds > 0.0) || !(rate_ > 0.0)) return 0;
  const double f = std::floor(seconds * rate_ + 1e-9);
  if (!std::isfinite(f)) return loop_ ? 0 : n - 1;
  if (loop_) return size_t(std::fmod(f, double(n)));
  return f >= double(n - 1) ? n - 1 : size_t(f);
}

size_t SeriesPlayer::show(double seconds) {
  if (!grid_) return 0;
  const size_t f = frameAt(seconds);
  if (f == frame_) return 0;
  size_t written = 0;
  if (f == frame_ + 1) {
    changed_.clear();
    const GridBox box = series_->stepTo(f, *grid_, &changed_);
    if (!box.empty()) grid_->changed(box);
    written = changed_.size();
  } else {
    series_->decode(f, *grid_);
    grid_->changed();
    written = series_->voxelCount();
  }
  frame_ = f;
  return written;
}

bool playSeries(VolumeActor& actor, std::shared_ptr<const VolumeSeries> series, double framesPerSecond, bool loop) {
  auto player = std::make_shared<SeriesPlayer>(std::move(series), framesPerSecond, loop);
  if (!player->grid()) return false;
  actor.valueRange = std::make_pair(player->series()->minValue(), player->series()->maxValue());
  actor.grid = player->grid();
  actor.series = std::move(player);
  return true;
}

}  // namespace nimbus
