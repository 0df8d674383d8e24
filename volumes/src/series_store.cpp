#include "nimbus/volumes/series_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>

#include "nimbus/engine/atomic_file.h"
#include "nimbus/engine/log.h"

namespace nimbus {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[16] = {'N', 'I', 'M', 'B', 'U', 'S', '-', 'S', 'E', 'R', 'I', 'E', 'S', '-', '1', '\n'};
constexpr uint64_t kEndMark = 0x5345524945535f31ull;  // "SERIES_1"
constexpr uint64_t kPiece = uint64_t(1) << 20;         // reads larger than the cache are applied in pieces of this
constexpr size_t kRecord = 8;                          // a change: local voxel index (u32), value (f32)
constexpr size_t kRun = 8;                             // a run of the first frame: count (u32), value (f32)

// Little binary writer and reader for the index.
struct Out {
  std::string bytes;
  template <class T>
  void put(const T& v) {
    bytes.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
};

struct In {
  const std::string& bytes;
  size_t at = 0;
  bool ok = true;
  template <class T>
  T get() {
    T v{};
    if (at + sizeof v > bytes.size()) {
      ok = false;
      return v;
    }
    std::memcpy(&v, bytes.data() + at, sizeof v);
    at += sizeof v;
    return v;
  }
};

std::string blockFileName(size_t span, size_t block) {
  char name[64];
  std::snprintf(name, sizeof name, "s%05zu-b%05zu.blk", span, block);
  return name;
}

bool isStoreFile(const fs::path& p) {
  const std::string n = p.filename().string();
  return n == "index.bin" || (n.size() == 17 && n[0] == 's' && n.substr(6, 2) == "-b" && p.extension() == ".blk");
}

glm::ivec3 voxelOf(size_t v, const glm::ivec3& dims) {
  const size_t sx = size_t(dims.x), sxy = sx * size_t(dims.y);
  return glm::ivec3(int(v % sx), int((v / sx) % size_t(dims.y)), int(v / sxy));
}

size_t indexOf(const glm::ivec3& p, const glm::ivec3& dims) {
  return (size_t(p.z) * size_t(dims.y) + size_t(p.y)) * size_t(dims.x) + size_t(p.x);
}

std::string errnoText() { return std::strerror(errno); }

}  // namespace

// ------------------------------------------------------------------ writer

SeriesStoreWriter::SeriesStoreWriter(const VolumeGrid& first, TrleParams params, SeriesStoreParams store)
    : params_(params), store_(std::move(store)), dims_(first.dims()), spacing_(first.spacing()), type_(first.sourceType()) {
  store_.spanFrames = std::max(store_.spanFrames, 1);
  std::error_code ec;
  fs::create_directories(store_.folder, ec);
  if (ec) {
    status_ = Error(store_.folder.string(), "", "cannot make the series store's folder: " + ec.message());
    return;
  }
  if (Status w = checkWritableFolder(store_.folder); !w) {
    status_ = w;
    return;
  }
  // The index first: a folder without one holds no store while this writes.
  std::vector<fs::path> old;
  for (const fs::directory_entry& e : fs::directory_iterator(store_.folder, ec))
    if (e.is_regular_file() && isStoreFile(e.path())) old.push_back(e.path());
  if (std::find(old.begin(), old.end(), store_.folder / "index.bin") != old.end())
    std::rotate(old.begin(), std::find(old.begin(), old.end(), store_.folder / "index.bin"), old.end());
  for (const fs::path& p : old) fs::remove(p, ec);
  current_.resize(first.voxelCount());
  for (size_t v = 0; v < current_.size(); ++v) {
    current_[v] = canonical(first.values()[v]);
    min_ = std::min(min_, current_[v]);
    max_ = std::max(max_, current_[v]);
    if (!params_.emptyUpTo || current_[v] > *params_.emptyUpTo) {
      const glm::ivec3 p = voxelOf(v, dims_);
      nonEmpty_ = nonEmpty_.merged(GridBox{p, p});
    }
  }
  spanFirst_ = current_;
  spanChanges_.assign(1, {});
  frames_ = 1;
}

float SeriesStoreWriter::canonical(float v) const {
  return params_.emptyUpTo && v <= *params_.emptyUpTo ? params_.emptyValue : v;
}

Status SeriesStoreWriter::append(const VolumeGrid& frame, const std::string& where) {
  if (!status_) return status_;
  const std::string at = where.empty() ? "frame " + std::to_string(frames_) : where;
  if (frame.dims() != dims_) return Error(at, "", "frame " + std::to_string(frames_) + " has other dims than the series' first frame");
  if (frame.spacing() != spacing_) return Error(at, "", "frame " + std::to_string(frames_) + " has another voxel spacing than the first");
  if (frame.sourceType() != type_)
    return Error(at, "", std::string("frame ") + std::to_string(frames_) + " holds " + voxelTypeName(frame.sourceType()) +
                             " voxels, the first frame " + voxelTypeName(type_));
  const bool newSpan = frames_ % size_t(store_.spanFrames) == 0;
  if (newSpan) {
    if (Status s = writeSpan(); !s) return status_ = s;
    spanChanges_.clear();
  }
  std::vector<std::pair<uint32_t, float>> changes;
  for (size_t v = 0; v < current_.size(); ++v) {
    const float c = canonical(frame.values()[v]);
    if (c == current_[v]) continue;
    changes.emplace_back(uint32_t(v), c);
    current_[v] = c;
    min_ = std::min(min_, c);
    max_ = std::max(max_, c);
    if (!params_.emptyUpTo || c > *params_.emptyUpTo) {
      const glm::ivec3 p = voxelOf(v, dims_);
      nonEmpty_ = nonEmpty_.merged(GridBox{p, p});
    }
  }
  if (newSpan) spanFirst_ = current_;
  spanChanges_.push_back(std::move(changes));
  ++frames_;
  return Ok{};
}

// The span just completed: its BON octree over cells of kCell^3 voxels,
// then one file per leaf.
Status SeriesStoreWriter::writeSpan() {
  const size_t span = spans_.size();
  constexpr int C = StreamedSeries::kCell;
  const glm::ivec3 cells = (dims_ + C - 1) / C;
  std::vector<uint64_t> cellChanges(size_t(cells.x) * size_t(cells.y) * size_t(cells.z), 0);
  auto cellOf = [&](uint32_t v) {
    const glm::ivec3 c = voxelOf(v, dims_) / C;
    return (size_t(c.z) * size_t(cells.y) + size_t(c.y)) * size_t(cells.x) + size_t(c.x);
  };
  for (const auto& frame : spanChanges_)
    for (const auto& [v, value] : frame) ++cellChanges[cellOf(v)];
  int root = 1;
  while (root < cells.x || root < cells.y || root < cells.z) root *= 2;
  // Leaves in depth-first order (octants x, then y, then z fastest).
  std::vector<StreamedSeries::Block> leaves;
  std::vector<uint32_t> cellLeaf(cellChanges.size(), 0);
  auto visit = [&](auto&& self, glm::ivec3 c0, int size) -> void {
    const glm::ivec3 c1 = glm::min(c0 + size, cells);  // exclusive
    if (glm::any(glm::greaterThanEqual(c0, cells))) return;
    uint64_t changes = 0;
    for (int z = c0.z; z < c1.z; ++z)
      for (int y = c0.y; y < c1.y; ++y)
        for (int x = c0.x; x < c1.x; ++x) changes += cellChanges[(size_t(z) * size_t(cells.y) + size_t(y)) * size_t(cells.x) + size_t(x)];
    StreamedSeries::Block b;
    b.lo = c0 * C;
    b.hi = glm::min(c1 * C, dims_) - 1;
    const glm::ivec3 n = b.hi - b.lo + 1;
    const uint64_t occupancy = 4 * uint64_t(n.x) * uint64_t(n.y) * uint64_t(n.z) + kRecord * changes;
    if (size > 1 && occupancy > store_.blockBytes) {
      const int h = size / 2;
      for (int k = 0; k < 8; ++k) self(self, c0 + glm::ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1) * h, h);
      return;
    }
    for (int z = c0.z; z < c1.z; ++z)
      for (int y = c0.y; y < c1.y; ++y)
        for (int x = c0.x; x < c1.x; ++x)
          cellLeaf[(size_t(z) * size_t(cells.y) + size_t(y)) * size_t(cells.x) + size_t(x)] = uint32_t(leaves.size());
    leaves.push_back(std::move(b));
  };
  visit(visit, glm::ivec3(0), root);
  // Each frame's changes sorted into their leaves, as records.
  const size_t nf = spanChanges_.size();
  std::vector<std::vector<std::string>> records(leaves.size(), std::vector<std::string>(nf));
  for (size_t l = 0; l < nf; ++l)
    for (const auto& [v, value] : spanChanges_[l]) {
      const uint32_t leaf = cellLeaf[cellOf(v)];
      const StreamedSeries::Block& b = leaves[leaf];
      const glm::ivec3 p = voxelOf(v, dims_) - b.lo, n = b.hi - b.lo + 1;
      const uint32_t local = uint32_t((size_t(p.z) * size_t(n.y) + size_t(p.y)) * size_t(n.x) + size_t(p.x));
      std::string& out = records[leaf][l];
      out.append(reinterpret_cast<const char*>(&local), 4);
      out.append(reinterpret_cast<const char*>(&value), 4);
    }
  for (size_t leaf = 0; leaf < leaves.size(); ++leaf) {
    StreamedSeries::Block& b = leaves[leaf];
    b.file = blockFileName(span, leaf);
    // The span's first frame as runs of equal values, x fastest.
    std::string data;
    uint32_t run = 0;
    float value = 0.0f;
    for (int z = b.lo.z; z <= b.hi.z; ++z)
      for (int y = b.lo.y; y <= b.hi.y; ++y)
        for (int x = b.lo.x; x <= b.hi.x; ++x) {
          const float v = spanFirst_[indexOf(glm::ivec3(x, y, z), dims_)];
          if (run > 0 && (v != value || run == UINT32_MAX)) {
            data.append(reinterpret_cast<const char*>(&run), 4);
            data.append(reinterpret_cast<const char*>(&value), 4);
            run = 0;
          }
          value = v;
          ++run;
        }
    data.append(reinterpret_cast<const char*>(&run), 4);
    data.append(reinterpret_cast<const char*>(&value), 4);
    b.keyBytes = data.size();
    for (size_t l = 0; l < nf; ++l) {
      b.counts.push_back(uint32_t(records[leaf][l].size() / kRecord));
      data += records[leaf][l];
      records[leaf][l] = {};
    }
    const fs::path file = store_.folder / b.file;
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(data.data(), std::streamsize(data.size()));
    out.close();
    if (!out) return Error(file.string(), "", "cannot write the series store's block: " + errnoText());
    diskBytes_ += data.size();
  }
  spans_.push_back(std::move(leaves));
  logInfo(store_.folder.string() + ": span " + std::to_string(span + 1) + " (frames " + std::to_string(span * size_t(store_.spanFrames)) +
          "-" + std::to_string(span * size_t(store_.spanFrames) + nf - 1) + ") written in " +
          std::to_string(spans_.back().size()) + " blocks");
  return Ok{};
}

Result<std::shared_ptr<const StreamedSeries>> SeriesStoreWriter::finish() {
  if (!status_) return status_.error();
  if (Status s = writeSpan(); !s) return s.error();
  Out o;
  o.bytes.append(kMagic, sizeof kMagic);
  o.put(store_.sourceKey);
  o.put(dims_);
  o.put(spacing_);
  o.put(uint8_t(type_));
  o.put(uint8_t(params_.emptyUpTo.has_value()));
  o.put(params_.emptyUpTo.value_or(0.0f));
  o.put(params_.emptyValue);
  o.put(min_);
  o.put(max_);
  o.put(nonEmpty_.lo);
  o.put(nonEmpty_.hi);
  o.put(uint32_t(frames_));
  o.put(uint32_t(store_.spanFrames));
  o.put(uint32_t(spans_.size()));
  for (const auto& blocks : spans_) {
    o.put(uint32_t(blocks.size()));
    for (const StreamedSeries::Block& b : blocks) {
      o.put(b.lo);
      o.put(b.hi);
      o.put(b.keyBytes);
      for (uint32_t c : b.counts) o.put(c);
    }
  }
  o.put(kEndMark);
  if (Status s = writeBytesAtomically(store_.folder / "index.bin", o.bytes.data(), o.bytes.size()); !s) return s.error();
  current_ = {}, spanFirst_ = {}, spanChanges_ = {};
  return StreamedSeries::open(store_.folder, store_.sourceKey, store_.memoryBudget);
}

// ------------------------------------------------------------------ store

Result<std::shared_ptr<const StreamedSeries>> StreamedSeries::open(const fs::path& folder, uint64_t sourceKey, uint64_t memoryBudget) {
  const fs::path indexFile = folder / "index.bin";
  std::ifstream in(indexFile, std::ios::binary);
  if (!in) return Error(indexFile.string(), "", "no series store here");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  In r{bytes};
  auto damaged = [&](const std::string& what) {
    return Error(indexFile.string(), "byte " + std::to_string(r.at), "the series store's index is damaged: " + what);
  };
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    return Error(indexFile.string(), "", "not a series store index of this version");
  r.at = sizeof kMagic;
  auto s = std::make_shared<StreamedSeries>();
  if (r.get<uint64_t>() != sourceKey) return Error(indexFile.string(), "", "the store was made from another source");
  s->dims_ = r.get<glm::ivec3>();
  s->spacing_ = r.get<vec3>();
  const uint8_t type = r.get<uint8_t>();
  const bool hasEmpty = r.get<uint8_t>() != 0;
  const float emptyUpTo = r.get<float>();
  if (hasEmpty) s->params_.emptyUpTo = emptyUpTo;
  s->params_.emptyValue = r.get<float>();
  s->min_ = r.get<float>();
  s->max_ = r.get<float>();
  s->nonEmpty_.lo = r.get<glm::ivec3>();
  s->nonEmpty_.hi = r.get<glm::ivec3>();
  s->frames_ = r.get<uint32_t>();
  s->spanFrames_ = r.get<uint32_t>();
  const uint32_t spans = r.get<uint32_t>();
  if (!r.ok || glm::any(glm::lessThan(s->dims_, glm::ivec3(1))) || glm::any(glm::greaterThan(s->dims_, glm::ivec3(65536))) ||
      type > uint8_t(VoxelType::Float32) || !(glm::all(glm::greaterThan(s->spacing_, vec3(0.0f)))) ||
      !std::isfinite(s->spacing_.x + s->spacing_.y + s->spacing_.z) || s->frames_ == 0 || s->spanFrames_ == 0 ||
      uint64_t(spans) != (s->frames_ + s->spanFrames_ - 1) / s->spanFrames_)
    return damaged("its header");
  s->type_ = VoxelType(type);
  s->folder_ = folder;
  s->budget_ = memoryBudget;
  s->spans_.resize(spans);
  for (uint32_t span = 0; span < spans; ++span) {
    const size_t nf = std::min(s->spanFrames_, s->frames_ - span * s->spanFrames_);
    const uint32_t blocks = r.get<uint32_t>();
    if (!r.ok || blocks == 0 || blocks > s->voxelCount()) return damaged("span " + std::to_string(span));
    std::vector<Block>& list = s->spans_[span];
    list.resize(blocks);
    uint64_t voxels = 0;
    for (uint32_t i = 0; i < blocks; ++i) {
      Block& b = list[i];
      b.lo = r.get<glm::ivec3>();
      b.hi = r.get<glm::ivec3>();
      b.keyBytes = r.get<uint64_t>();
      b.counts.resize(nf);
      for (uint32_t& c : b.counts) c = r.get<uint32_t>();
      if (!r.ok || glm::any(glm::lessThan(b.lo, glm::ivec3(0))) || glm::any(glm::greaterThanEqual(b.hi, s->dims_)) ||
          glm::any(glm::lessThan(b.hi, b.lo)) || b.keyBytes % kRun != 0 || b.keyBytes == 0)
        return damaged("block " + std::to_string(i) + " of span " + std::to_string(span));
      const glm::ivec3 n = b.hi - b.lo + 1;
      const uint64_t count = uint64_t(n.x) * uint64_t(n.y) * uint64_t(n.z);
      if (b.keyBytes > count * kRun) return damaged("block " + std::to_string(i) + " of span " + std::to_string(span));
      voxels += count;
      b.file = blockFileName(span, i);
      uint64_t at = b.keyBytes;
      b.offsets.resize(nf);
      for (size_t l = 0; l < nf; ++l) {
        if (b.counts[l] > count) return damaged("block " + std::to_string(i) + " of span " + std::to_string(span));
        b.offsets[l] = at;
        at += uint64_t(b.counts[l]) * kRecord;
      }
      std::error_code ec;
      const fs::path file = folder / b.file;
      const uintmax_t size = fs::file_size(file, ec);
      if (ec) return Error(file.string(), "", "a block of the series store is missing: " + ec.message());
      if (size != at)
        return Error(file.string(), "", "a block of the series store holds " + std::to_string(size) + " bytes, its index says " +
                                            std::to_string(at));
      s->diskBytes_ += at;
      s->indexBytes_ += sizeof(Block) + b.file.capacity() + nf * (sizeof(uint32_t) + sizeof(uint64_t));
    }
    if (voxels != s->voxelCount()) return damaged("the blocks of span " + std::to_string(span) + " do not cover the grid once");
  }
  if (r.get<uint64_t>() != kEndMark || !r.ok || r.at != bytes.size()) return damaged("its end");
  if (s->indexBytes_ > memoryBudget)
    return Error(folder.string(), "", "the series store's index alone takes " + std::to_string(s->indexBytes_) +
                                          " bytes, more than the memory budget of " + std::to_string(memoryBudget));
  return std::shared_ptr<const StreamedSeries>(std::move(s));
}

size_t StreamedSeries::blocks() const {
  size_t n = 0;
  for (const auto& s : spans_) n += s.size();
  return n;
}

uint64_t StreamedSeries::bytesHeld() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return indexBytes_ + stats_.bytesCached;
}

SeriesStoreStats StreamedSeries::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

std::string StreamedSeries::error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return error_;
}

bool StreamedSeries::readFile(const Block& block, uint64_t offset, uint64_t size, char* out) const {
  const fs::path file = folder_ / block.file;
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    error_ = file.string() + ": cannot read the series store's block: " + errnoText();
    return false;
  }
  uint64_t done = 0;
  while (done < size) {
    const ssize_t got = ::pread(fd, out + done, size_t(size - done), off_t(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) {
      error_ = file.string() + ": the series store's block ends early (at byte " + std::to_string(offset + done) + ")";
      ::close(fd);
      return false;
    }
    done += uint64_t(got);
  }
  ::close(fd);
  ++stats_.reads;
  stats_.bytesRead += size;
  return true;
}

bool StreamedSeries::withData(size_t s, size_t b, int l, const std::function<void(const char*, size_t)>& apply) const {
  const Block& block = spans_[s][b];
  const uint64_t offset = l < 0 ? 0 : block.offsets[size_t(l)];
  const uint64_t size = l < 0 ? block.keyBytes : uint64_t(block.counts[size_t(l)]) * kRecord;
  const uint64_t key = (uint64_t(s) << 40) | (uint64_t(b) << 20) | uint64_t(l + 1);
  if (auto it = cached_.find(key); it != cached_.end()) {
    lru_.splice(lru_.begin(), lru_, it->second);
    ++stats_.cacheHits;
    apply(it->second->second.data(), it->second->second.size());
    return true;
  }
  const uint64_t room = budget_ - indexBytes_;
  if (size > room) {
    // Larger than the cache: read and applied in pieces (whole records).
    const uint64_t unit = l < 0 ? kRun : kRecord;
    const uint64_t piece = std::max<uint64_t>(kPiece / unit, 1) * unit;
    Bytes buffer(size_t(std::min(size, piece)));
    for (uint64_t at = 0; at < size; at += piece) {
      const uint64_t n = std::min(piece, size - at);
      if (!readFile(block, offset + at, n, buffer.data())) return false;
      apply(buffer.data(), size_t(n));
    }
    return true;
  }
  Bytes data(static_cast<size_t>(size));
  if (!readFile(block, offset, size, data.data())) return false;
  apply(data.data(), data.size());
  while (stats_.bytesCached + size > room && !lru_.empty()) {
    stats_.bytesCached -= lru_.back().second.size();
    cached_.erase(lru_.back().first);
    lru_.pop_back();
  }
  stats_.bytesCached += size;
  stats_.peakBytesCached = std::max(stats_.peakBytesCached, stats_.bytesCached);
  lru_.emplace_front(key, std::move(data));
  cached_[key] = lru_.begin();
  return true;
}

void StreamedSeries::forEachChange(size_t s, size_t b, size_t l, const std::function<void(const glm::ivec3&, float)>& fn) const {
  const Block& block = spans_[s][b];
  const glm::ivec3 n = block.hi - block.lo + 1;
  const uint32_t count = uint32_t(size_t(n.x) * size_t(n.y) * size_t(n.z));
  withData(s, b, int(l), [&](const char* data, size_t size) {
    for (size_t at = 0; at + kRecord <= size; at += kRecord) {
      uint32_t local;
      float value;
      std::memcpy(&local, data + at, 4);
      std::memcpy(&value, data + at + 4, 4);
      if (local >= count) {
        error_ = (folder_ / block.file).string() + ": a change names voxel " + std::to_string(local) + " of a block of " +
                 std::to_string(count);
        continue;
      }
      fn(block.lo + glm::ivec3(int(local % uint32_t(n.x)), int(local / uint32_t(n.x) % uint32_t(n.y)),
                               int(local / (uint32_t(n.x) * uint32_t(n.y)))),
         value);
    }
  });
}

GridBox StreamedSeries::stepTo(size_t f, VolumeGrid& grid, std::vector<uint32_t>* changed) const {
  GridBox box;
  if (f == 0 || f >= frames_) return box;
  std::lock_guard<std::mutex> lock(mutex_);
  ++stats_.framesStepped;
  const size_t s = f / spanFrames_, l = f % spanFrames_;
  std::vector<float>& values = grid.values();
  for (size_t b = 0; b < spans_[s].size(); ++b) {
    const Block& block = spans_[s][b];
    if (block.counts[l] == 0) {
      ++stats_.blocksSkipped;
      continue;
    }
    forEachChange(s, b, l, [&](const glm::ivec3& p, float value) {
      const size_t v = indexOf(p, dims_);
      values[v] = value;
      if (changed) changed->push_back(uint32_t(v));
      box = box.merged(GridBox{p, p});
    });
  }
  return box;
}

std::shared_ptr<const SeriesWindow> StreamedSeries::window(size_t f) const {
  auto w = std::make_shared<SeriesWindow>();
  f = std::min(f, frames_ - 1);
  const size_t s = f / spanFrames_, first = s * spanFrames_;
  w->span = s;
  w->from = uint32_t(f);
  w->end = uint32_t(std::min(first + spanFrames_, frames_));
  std::lock_guard<std::mutex> lock(mutex_);
  for (size_t b = 0; b < spans_[s].size(); ++b) {
    for (size_t l = f - first + 1; first + l < w->end; ++l) {
      if (spans_[s][b].counts[l] == 0) continue;
      ++stats_.windowReads;
      forEachChange(s, b, l, [&](const glm::ivec3& p, float value) {
        w->records.push_back(SeriesWindow::Record{uint32_t(indexOf(p, dims_)), uint32_t(first + l), value});
      });
    }
  }
  std::sort(w->records.begin(), w->records.end(), [](const SeriesWindow::Record& a, const SeriesWindow::Record& b) {
    return a.voxel < b.voxel || (a.voxel == b.voxel && a.frame < b.frame);
  });
  return w;
}

void StreamedSeries::decode(size_t f, VolumeGrid& grid) const {
  f = std::min(f, frames_ - 1);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.framesDecoded;
    const size_t s = f / spanFrames_, last = f % spanFrames_;
    std::vector<float>& values = grid.values();
    for (size_t b = 0; b < spans_[s].size(); ++b) {
      const Block& block = spans_[s][b];
      const glm::ivec3 n = block.hi - block.lo + 1;
      const size_t count = size_t(n.x) * size_t(n.y) * size_t(n.z);
      size_t next = 0;         // the block's voxels filled so far (x fastest)
      glm::ivec3 p = block.lo;  // the next one's
      withData(s, b, -1, [&](const char* data, size_t size) {
        for (size_t at = 0; at + kRun <= size; at += kRun) {
          uint32_t run;
          float value;
          std::memcpy(&run, data + at, 4);
          std::memcpy(&value, data + at + 4, 4);
          for (uint32_t i = 0; i < run && next < count; ++i, ++next) {
            values[indexOf(p, dims_)] = value;
            if (++p.x > block.hi.x) {
              p.x = block.lo.x;
              if (++p.y > block.hi.y) p.y = block.lo.y, ++p.z;
            }
          }
        }
      });
      if (next != count) error_ = (folder_ / block.file).string() + ": its first frame's runs cover " + std::to_string(next) +
                                  " of the block's " + std::to_string(count) + " voxels";
      for (size_t l = 1; l <= last; ++l)
        if (block.counts[l] > 0) forEachChange(s, b, l, [&](const glm::ivec3& q, float value) { values[indexOf(q, dims_)] = value; });
    }
  }
  grid.finalize();
}

// ------------------------------------------------------------------ encoder

Status SeriesEncoder::add(const VolumeGrid& frame, const TrleParams& params, const std::string& where) {
  if (memory_) return memory_->append(frame, where);
  if (disk_) return disk_->append(frame, where);
  if (!store_) {
    memory_.emplace(frame, params);
    return Ok{};
  }
  disk_.emplace(frame, params, *store_);
  return disk_->status();
}

size_t SeriesEncoder::frames() const { return memory_ ? memory_->frames() : disk_ ? disk_->frames() : 0; }

Result<std::shared_ptr<const VolumeSeries>> SeriesEncoder::finish() {
  if (memory_) return std::shared_ptr<const VolumeSeries>(memory_->finish());
  if (!disk_) return Error("", "", "a series needs at least one frame");
  Result<std::shared_ptr<const StreamedSeries>> s = disk_->finish();
  if (!s) return s.error();
  return std::shared_ptr<const VolumeSeries>(*s);
}

}  // namespace nimbus
