// Temporal run-length encoding of a volume series (paper 003, Tost et al.,
// "Ray-casting time-varying volume data sets with frame-to-frame
// coherence", SPIE VDA 2006, Sec. 4; digest seed-003-notes.md).
//
// Each voxel's values through the frames are kept as codes (value, end
// frame): a code holds from the previous code's end (0 for the first) up
// to its end, exclusive; the last code ends at the frame count. The end is
// stored as an absolute frame (not a run length), so "when does this
// voxel next change" is one lookup, and it is 32 bits, so a series may
// have any number of frames (the paper's 1-byte field allows 255).
//
// Empty values (at or below `emptyUpTo`, when given) are one class: every
// one is stored as `emptyValue`, and a voxel whose values only move among
// empty ones keeps one code (the paper ignores such variations). The
// decoded frame therefore differs from the raw one there; the reference a
// coherent renderer is checked against is the decoded frame (digest
// pitfall 4).
//
// Lookups are stateless (a binary search among the voxel's codes), so any
// number of threads read at once and a frame is reached from any other
// (the paper's per-voxel "current code" pointer would race between rays
// and assumes forward playback). Going forward frame by frame touches
// only the voxels whose code starts at the new frame (`changesAt`).
//
// Units: values in data units, frames as indices 0 .. frames() - 1.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "nimbus/engine/result.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

struct TrleParams {
  std::optional<float> emptyUpTo;  // values <= this are empty (one class)
  float emptyValue = 0.0f;         // what an empty voxel decodes to (must itself be empty)
};

// What a time-varying actor plays: the frames of a series, reached by
// decoding one whole or by stepping forward from the one before. Held in
// memory (TrleSeries) or streamed from a store on disk (StreamedSeries,
// series_store.h). Both give the same values: each frame's canonical
// values (empty ones as `emptyValue`).
class VolumeSeries {
 public:
  virtual ~VolumeSeries() = default;
  glm::ivec3 dims() const { return dims_; }
  vec3 spacing() const { return spacing_; }
  VoxelType sourceType() const { return type_; }
  size_t frames() const { return frames_; }
  size_t voxelCount() const { return size_t(dims_.x) * size_t(dims_.y) * size_t(dims_.z); }
  const TrleParams& params() const { return params_; }
  // The range of the decoded values over every frame (what an actor's
  // tables span, fixed for the whole series).
  float minValue() const { return min_; }
  float maxValue() const { return max_; }
  // The temporal bounding box (SL1): voxels non-empty at some frame; empty
  // when every voxel is always empty.
  const GridBox& nonEmptyBox() const { return nonEmpty_; }
  uint64_t rawBytes() const;  // voxels x frames x the source type's bytes

  // Frame f decoded into `grid` (of the series' dims; its range finalized).
  virtual void decode(size_t f, VolumeGrid& grid) const = 0;
  std::shared_ptr<VolumeGrid> decode(size_t f) const;
  // Brings `grid`, decoded at frame f - 1, to frame f: writes the voxels
  // that change (appended to `changed` when given) and returns their
  // bounding box (empty when none).
  virtual GridBox stepTo(size_t f, VolumeGrid& grid, std::vector<uint32_t>* changed = nullptr) const = 0;
  // The bytes this series holds in memory now.
  virtual uint64_t bytesHeld() const = 0;

 protected:
  TrleParams params_;
  glm::ivec3 dims_{0};
  vec3 spacing_{1.0f};
  VoxelType type_ = VoxelType::Float32;
  size_t frames_ = 0;
  GridBox nonEmpty_;
  float min_ = 0.0f, max_ = 0.0f;
};

uint64_t bytesOfVoxelType(VoxelType t);

class TrleSeries final : public VolumeSeries {
 public:
  // Codes are counted in 32 bits: a series needing more is refused (it
  // belongs out of core).
  static constexpr uint64_t kMaxCodes = uint64_t(1) << 32;

  class Builder {
   public:
    // The first frame fixes the dims, spacing and source type.
    Builder(const VolumeGrid& first, TrleParams params);
    // Appends the next frame: an error (and nothing appended) when its
    // dims, spacing or source type differ, or the codes would pass kMaxCodes.
    Status append(const VolumeGrid& frame, const std::string& where = "");
    size_t frames() const { return frames_; }
    // The series; the builder is left empty.
    std::shared_ptr<const TrleSeries> finish();

   private:
    float canonical(float v) const;
    TrleParams params_;
    glm::ivec3 dims_;
    vec3 spacing_;
    VoxelType type_;
    size_t frames_ = 0;
    std::vector<float> first_, current_;  // the canonical values of frame 0 and of the last frame appended
    std::vector<uint64_t> changeStart_;   // per frame f >= 1: where its changes begin in changes_
    std::vector<uint32_t> changes_;       // voxel indices, frame by frame
    std::vector<float> changeValues_;     // their new values
    GridBox nonEmpty_;
    float min_ = INFINITY, max_ = -INFINITY;
  };

  // Voxel `v` (VolumeGrid::index) at frame f (clamped to the series).
  float value(size_t v, size_t f) const;
  // The first frame after f at which voxel v's value differs (frames() when never).
  size_t nextChange(size_t v, size_t f) const;
  // The voxels whose value changes at frame f >= 1 (their code starts at f).
  const uint32_t* changesAt(size_t f, size_t& count) const;

  // Paper 003, Sec. 4: the codes (all voxels, all runs), the ratio
  // R_coh = codes / (voxels x frames), and the bytes the paper's layout
  // takes, Occ_TRL = sum over voxels of (1 + codes x (b + 1)) with b the
  // bytes of the source type, against Occ_reg = voxels x frames x b.
  uint64_t codes() const { return values_.size(); }
  double coherence() const { return double(codes()) / (double(voxelCount()) * double(frames_)); }
  uint64_t paperBytes() const;
  // The bytes this encoding holds (32-bit offsets, floats, 32-bit ends and
  // the per-frame change lists).
  uint64_t bytesHeld() const override;

  using VolumeSeries::decode;
  void decode(size_t f, VolumeGrid& grid) const override;
  GridBox stepTo(size_t f, VolumeGrid& grid, std::vector<uint32_t>* changed = nullptr) const override;

 private:
  std::vector<uint32_t> offsets_;  // voxelCount() + 1: each voxel's first code
  std::vector<float> values_;      // per code
  std::vector<uint32_t> ends_;     // per code: its end frame, exclusive
  std::vector<uint64_t> changeStart_;  // frames() + 1: frame f's changes are [changeStart_[f], changeStart_[f + 1])
  std::vector<uint32_t> changes_;
};

// A series played against scene time (a time-varying volume actor): the
// frame shown at time t is floor(t x rate), held at the last frame or
// looped; the actor's grid is the player's, decoded at that frame. Each
// step forward writes only the voxels that change (GridBox for
// VolumeGrid::changed, so bricks and masks are updated there); any other
// jump decodes the frame whole. Frame thread only.
class SeriesPlayer {
 public:
  SeriesPlayer(std::shared_ptr<const VolumeSeries> series, double framesPerSecond, bool loop);
  const std::shared_ptr<const VolumeSeries>& series() const { return series_; }
  const std::shared_ptr<VolumeGrid>& grid() const { return grid_; }
  double framesPerSecond() const { return rate_; }
  bool loops() const { return loop_; }
  size_t frameAt(double seconds) const;
  size_t frame() const { return frame_; }
  // Shows the frame of scene time t; returns the voxels written (0 when
  // the frame did not change).
  size_t show(double seconds);

 private:
  std::shared_ptr<const VolumeSeries> series_;
  std::shared_ptr<VolumeGrid> grid_;
  std::vector<uint32_t> changed_;  // a step's voxels (kept for its capacity)
  double rate_;
  bool loop_;
  size_t frame_ = 0;
};

}  // namespace nimbus
