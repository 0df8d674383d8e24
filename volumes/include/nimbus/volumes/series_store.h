// Out-of-core time-varying series (paper 003, Sec. 6; digest
// seed-003-notes.md 2.6): a series too long to hold in memory is written
// once to a store on disk and streamed from it while it plays, holding at
// most a memory budget of it at once.
//
// The store splits the series into time spans of `spanFrames` frames and
// each span spatially by a BON octree whose subdivision criterion is
// memory occupancy: a node splits while its voxels' codes in the span (one
// per voxel, plus one per change; 4 and 8 bytes) take more than
// `blockBytes`, so the octree is deeper where the data varies more. Only
// the leaves (blocks) are stored, one file each, named by span and by
// their place in the octree's depth-first order. A block file holds the
// block's values at the span's first frame (runs of equal values), then,
// frame by frame, the block's changes from the frame before (local voxel
// index, value): the codes that start at that frame. Stepping forward
// reads only those (the paper's "split so that only the current codes
// for frame f are read"), and a block that does not change at a frame is
// not read at all (counted as skipped); a jump reads each block's first
// frame of the span and its changes up to the frame, so spans bound what a
// jump reads.
//
// What the paper does with blocks beyond that has no use here: its ray
// caster held one block in memory and composited the blocks' sub-images
// front to back (skipping those already opaque). nimbus decodes the frame
// into one VolumeGrid (the actor's working frame, like a static actor's
// grid, outside the budget) and casts it whole, and the T-Buffer keeps
// the pixels whose rays end before a change or see none, which is the
// sub-image skipping at pixel grain.
//
// The budget covers what the series holds in memory: the index (per block
// and frame, a change count) and a cache of the blocks' data last read
// (least recently used first out). A series that fits plays from memory
// after its first pass; one that does not streams every frame from disk.
// A read larger than the cache is applied in pieces of 1 MiB.
//
// Files: `index.bin` (written last, through a temporary file and a
// rename: a store without one is not a store) and `s<span>-b<block>.blk`.
// Opening checks the index (its magic, version, source key and sizes) and
// every block file's size against it; a store of another source key is
// made again by its writer. Reads that fail at play time (a file removed
// or cut under a running store) leave the frame as it was and are kept as
// error(), which `--stats` reports.
//
// Threads: decode() and stepTo() may be called from any thread (one at a
// time: they take a lock); the counters are read under it.
#pragma once

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "nimbus/volumes/trle.h"

namespace nimbus {

struct SeriesStoreParams {
  std::filesystem::path folder;
  uint64_t memoryBudget = uint64_t(256) << 20;  // bytes of the series held in memory at once
  int spanFrames = 10;                          // frames a time span holds
  uint64_t blockBytes = uint64_t(64) << 20;     // the BON octree splits nodes above this occupancy
  uint64_t sourceKey = 0;                       // what the store is made from
};

// What a streamed series did since it was opened.
struct SeriesStoreStats {
  uint64_t reads = 0, bytesRead = 0;  // from disk
  uint64_t cacheHits = 0;             // block data found in memory
  uint64_t blocksSkipped = 0;         // block steps with no change at their frame (nothing read)
  uint64_t bytesCached = 0, peakBytesCached = 0;
  uint64_t framesStepped = 0, framesDecoded = 0;
  uint64_t windowReads = 0;  // a block's changes at a frame, read for a batch window
};

// The changes of a span's frames after `from`, read once for batch
// rendering over a store (a batch cast reads frames ahead of the decoded
// one): per voxel, its values at those frames, by voxel then frame.
struct SeriesWindow {
  struct Record {
    uint32_t voxel, frame;
    float value;
  };
  size_t span = 0;
  uint32_t from = 0, end = 0;  // the frames (from, end) it covers
  std::vector<Record> records;
  // Voxel v's latest change at or before frame g (g < end): false when it
  // has none after `from` (then its value is the decoded frame's, at any
  // frame in [from, g]).
  bool latest(uint32_t v, uint32_t g, float& value) const {
    auto it = std::upper_bound(records.begin(), records.end(), std::pair<uint32_t, uint32_t>(v, g),
                               [](const std::pair<uint32_t, uint32_t>& k, const Record& r) {
                                 return k.first < r.voxel || (k.first == r.voxel && k.second < r.frame);
                               });
    if (it == records.begin() || (--it)->voxel != v) return false;
    value = it->value;
    return true;
  }
  uint64_t bytes() const { return records.capacity() * sizeof(Record); }
};

class StreamedSeries final : public VolumeSeries {
 public:
  static constexpr int kCell = 16;  // voxels a side of the octree's smallest node

  // An error when the folder holds no store, one of another source key, or
  // one whose files do not match its index, or when the index alone takes
  // more than the budget.
  static Result<std::shared_ptr<const StreamedSeries>> open(const std::filesystem::path& folder, uint64_t sourceKey,
                                                            uint64_t memoryBudget);

  using VolumeSeries::decode;
  void decode(size_t f, VolumeGrid& grid) const override;
  GridBox stepTo(size_t f, VolumeGrid& grid, std::vector<uint32_t>* changed = nullptr) const override;
  uint64_t bytesHeld() const override;  // the index and the cache
  // Batch rendering: the changes of frame f's span after f, each block's
  // lists read once (counted in stats().windowReads).
  std::shared_ptr<const SeriesWindow> window(size_t f) const;
  uint32_t changeCount(size_t span, size_t block, size_t frameOfSpan) const { return spans_[span][block].counts[frameOfSpan]; }

  const std::filesystem::path& folder() const { return folder_; }
  uint64_t memoryBudget() const { return budget_; }
  size_t spanFrames() const { return spanFrames_; }
  size_t spans() const { return spans_.size(); }
  size_t blocks(size_t span) const { return spans_[span].size(); }
  size_t blocks() const;
  GridBox blockBox(size_t span, size_t block) const { return GridBox{spans_[span][block].lo, spans_[span][block].hi}; }
  uint64_t diskBytes() const { return diskBytes_; }
  uint64_t indexBytes() const { return indexBytes_; }
  SeriesStoreStats stats() const;
  // The last read that failed ("" when none).
  std::string error() const;

 private:
  friend class SeriesStoreWriter;
  struct Block {
    glm::ivec3 lo{0}, hi{0};              // voxels, inclusive
    uint64_t keyBytes = 0;                // the span's first frame, as runs
    std::vector<uint32_t> counts;         // per frame of the span: its changes
    std::vector<uint64_t> offsets;        // per frame: where its changes start in the file
    std::string file;
  };
  using Bytes = std::vector<char>;
  // Block b of span s, frame l of the span (-1: its first frame's values),
  // applied to `grid` through `apply` (in pieces when it is larger than the
  // cache). False (error_ set) when the read fails.
  bool withData(size_t s, size_t b, int l, const std::function<void(const char*, size_t)>& apply) const;
  bool readFile(const Block& block, uint64_t offset, uint64_t size, char* out) const;
  // The changes of block b of span s at frame l of the span: each voxel
  // (index space) and its value; a record naming a voxel outside the block
  // is skipped and kept as error_.
  void forEachChange(size_t s, size_t b, size_t l, const std::function<void(const glm::ivec3&, float)>& fn) const;

  std::filesystem::path folder_;
  uint64_t budget_ = 0, indexBytes_ = 0, diskBytes_ = 0;
  size_t spanFrames_ = 1;
  std::vector<std::vector<Block>> spans_;

  mutable std::mutex mutex_;
  mutable std::list<std::pair<uint64_t, Bytes>> lru_;  // most recent first
  mutable std::unordered_map<uint64_t, std::list<std::pair<uint64_t, Bytes>>::iterator> cached_;
  mutable SeriesStoreStats stats_;
  mutable std::string error_;
};

// Encodes a series frame by frame into a store (the counterpart of
// TrleSeries::Builder): the frames come in order; a span is written when
// it is complete, and the index when the last is. What it holds meanwhile:
// the last frame, the span's first frame and the span's changes.
class SeriesStoreWriter {
 public:
  // Fails (status()) when the folder cannot be made; removes the index and
  // block files of a store there before.
  SeriesStoreWriter(const VolumeGrid& first, TrleParams params, SeriesStoreParams store);
  const Status& status() const { return status_; }
  Status append(const VolumeGrid& frame, const std::string& where = "");
  size_t frames() const { return frames_; }
  // Writes the last span and the index, and opens the store.
  Result<std::shared_ptr<const StreamedSeries>> finish();

 private:
  float canonical(float v) const;
  Status writeSpan();

  TrleParams params_;
  SeriesStoreParams store_;
  Status status_ = Ok{};
  glm::ivec3 dims_;
  vec3 spacing_;
  VoxelType type_;
  size_t frames_ = 0;
  std::vector<float> current_, spanFirst_;
  std::vector<std::vector<std::pair<uint32_t, float>>> spanChanges_;  // per frame of the span: (voxel, value)
  std::vector<std::vector<StreamedSeries::Block>> spans_;
  uint64_t diskBytes_ = 0;
  GridBox nonEmpty_;
  float min_ = INFINITY, max_ = -INFINITY;
};

// Encodes a series frame by frame in memory (TrleSeries) or, given store
// parameters, into a store on disk (StreamedSeries): what the loaders feed.
class SeriesEncoder {
 public:
  explicit SeriesEncoder(std::optional<SeriesStoreParams> store = std::nullopt) : store_(std::move(store)) {}
  // The first frame starts the encoding with `params` (ignored after).
  Status add(const VolumeGrid& frame, const TrleParams& params, const std::string& where = "");
  size_t frames() const;
  Result<std::shared_ptr<const VolumeSeries>> finish();

 private:
  std::optional<SeriesStoreParams> store_;
  std::optional<TrleSeries::Builder> memory_;
  std::optional<SeriesStoreWriter> disk_;
};

}  // namespace nimbus
