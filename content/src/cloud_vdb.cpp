// OpenVDB import and export of cloud fields (kept in one file: the OpenVDB
// headers are heavy).
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>
#include <cmath>
#include <fstream>
#include <map>
#include <mutex>

#include "nimbus/content/clouds.h"
#include "nimbus/engine/log.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

void initializeOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

// OpenVDB trusts the sizes a file gives while it reads it (a corrupt
// string length or compressed-block size becomes a multi-gigabyte
// allocation before nimbus sees a grid). While OpenVDB reads, the address
// space may grow by at most what the file can expand to, and never more
// than the memory limit (--memory-limit): a larger
// allocation fails with bad_alloc, which OpenVDB passes on as an exception
// and the import reports. Scene loading runs before any render thread, so
// nothing else allocates meanwhile. (Under AddressSanitizer the guard is
// off: its shadow memory makes address-space limits meaningless.)
#if defined(__SANITIZE_ADDRESS__)
#define NIMBUS_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define NIMBUS_ASAN 1
#endif
#endif

class AddressSpaceGuard {
 public:
  explicit AddressSpaceGuard(const std::filesystem::path& file) {
#ifndef NIMBUS_ASAN
    if (getrlimit(RLIMIT_AS, &previous_) != 0) return;
    uint64_t pages = 0;
    std::ifstream("/proc/self/statm") >> pages;  // virtual size in pages
    if (pages == 0) return;
    // What reading can need: deflate expands at most 1032 times (blosc
    // less), so 1100 times the file plus room for OpenVDB's own tables,
    // and never more than the memory limit.
    std::error_code ec;
    const uint64_t fileSize = std::filesystem::file_size(file, ec);
    const uint64_t growth = std::min<uint64_t>(memoryLimit(), (ec ? 0 : fileSize) * 1100 + (uint64_t(512) << 20));
    const uint64_t limit = pages * uint64_t(sysconf(_SC_PAGESIZE)) + growth;
    if (previous_.rlim_cur != RLIM_INFINITY && previous_.rlim_cur <= limit) return;
    rlimit next = previous_;
    next.rlim_cur = rlim_t(limit);
    active_ = setrlimit(RLIMIT_AS, &next) == 0;
#endif
  }
  ~AddressSpaceGuard() {
    if (active_) setrlimit(RLIMIT_AS, &previous_);
  }
  AddressSpaceGuard(const AddressSpaceGuard&) = delete;
  AddressSpaceGuard& operator=(const AddressSpaceGuard&) = delete;

 private:
  rlimit previous_{};
  bool active_ = false;
};

// A .vdb walked before OpenVDB reads it, every length checked against the
// file: OpenVDB allocates whatever a corrupt length says (a string, a
// metadata value, a compressed block) and, for a block stored raw, reads
// as many bytes as the file says into a buffer of the size it expects. The
// walk covers what importVdbCloud makes OpenVDB read: the header, the file
// metadata, the grid descriptors, every grid's metadata and transform, and
// the whole tree (topology and leaf data) of every float grid. The layout
// is OpenVDB's io::Archive format for file versions 222 to 224 (io/File,
// io/Archive, io/Compression, tree/RootNode, InternalNode, LeafNode).
class VdbWalk {
 public:
  explicit VdbWalk(const std::filesystem::path& file) : where_(file.string()), in_(file, std::ios::binary) {
    std::error_code ec;
    size_ = std::filesystem::file_size(file, ec);
    ok_ = bool(in_) && !ec;
  }

  Status check() {
    if (!ok_) return Error(where_, "", "cannot read the file");
    if (i64() != 0x56444220) return Error(where_, "", "not an OpenVDB file (no VDB magic number)");
    // Versions before 222 lay the header out otherwise (a 16-byte UUID before
    // 218, a compression byte in 220 and 221, no instance parent before 216,
    // an older transform before 219); walking them with this layout would let
    // a corrupt old file past the check, so only the layouts walked here are
    // accepted: 222 to OPENVDB_FILE_VERSION (224), OpenVDB 2.0 onward.
    const uint32_t version = u32();
    if (!ok_ || version < 222 || version > openvdb::OPENVDB_FILE_VERSION)
      return Error(where_, "", "OpenVDB file version " + std::to_string(version) + " is not supported (222 to " +
                                   std::to_string(openvdb::OPENVDB_FILE_VERSION) +
                                   " are: files written by OpenVDB 2.0 or later; re-save older ones with a current OpenVDB)");
    u32(), u32();  // library version
    char offsets = 0;
    bytes(&offsets, 1);
    if (ok_ && !offsets) return Error(where_, "", "written without grid offsets (an OpenVDB file older than 2.0): not supported");
    if (!skip(36)) return failed();  // UUID, as text
    what_ = "the file metadata";
    if (!metaMap()) return failed();
    what_ = "the grid descriptors";
    const uint32_t count = u32();
    if (!ok_ || count > 1u << 16) return failed();
    std::vector<Grid> grids;
    for (uint32_t g = 0; g < count && ok_; ++g) {
      Grid grid;
      if (!text(1 << 16, &grid.name)) return failed();
      std::string type;
      if (!text(256, &type)) return failed();
      grid.half = type == "Tree_float_5_4_3_HalfFloat";
      grid.floatTree = grid.half || type == "Tree_float_5_4_3";
      if (!text(1 << 16, &grid.parent)) return failed();  // instance parent
      const int64_t gridPos = i64(), blockPos = i64(), endPos = i64();
      if (!ok_ || gridPos < 0 || blockPos < gridPos || endPos < blockPos || uint64_t(endPos) > size_) return failed();
      grid.start = uint64_t(gridPos), grid.blocks = uint64_t(blockPos), grid.end = uint64_t(endPos);
      grids.push_back(grid);
      if (!seek(grid.end)) return failed();
    }
    // A float instance shares its parent's tree, which OpenVDB reads in its
    // place: the parent must be a float grid, whose tree is walked below.
    for (const Grid& g : grids) {
      if (!g.floatTree || g.parent.empty()) continue;
      const auto parent = std::find_if(grids.begin(), grids.end(), [&](const Grid& o) { return o.name == g.parent; });
      if (parent == grids.end() || !parent->floatTree || !parent->parent.empty())
        return Error(where_, "", "not a readable OpenVDB file: a float grid is an instance of a grid that is missing or not a float grid");
    }
    for (const Grid& g : grids)
      if (Status s = grid(g); !s) return s;
    return Ok{};
  }

 private:
  struct Grid {
    std::string name, parent;
    uint64_t start = 0, blocks = 0, end = 0;
    bool floatTree = false, half = false;
  };
  using Mask = std::vector<uint8_t>;

  // A grid: compression flags, metadata, transform; for a float grid that
  // is not an instance, the tree's topology (ending where the data blocks
  // start) and the leaves' data (ending where the grid ends).
  Status grid(const Grid& g) {
    what_ = "a grid's metadata";
    if (!seek(g.start)) return failed();
    compression_ = u32();
    if (!metaMap()) return failed();
    std::string map;
    if (!text(256, &map)) return failed();
    if (!g.floatTree) return Ok{};  // only float trees are read
    // The bytes of each linear map OpenVDB reads after the map's name
    // (io/Transform, math/Maps: Vec3d and Mat4d members).
    static const std::map<std::string, uint32_t> mapBytes = {
        {"UniformScaleMap", 120}, {"ScaleMap", 120}, {"UniformScaleTranslateMap", 144}, {"ScaleTranslateMap", 144},
        {"TranslationMap", 24},   {"AffineMap", 128}, {"UnitaryMap", 128}};
    const auto m = mapBytes.find(map);
    if (m == mapBytes.end()) return Error(where_, "", "a grid's transform (" + map + ") is not linear: not supported");
    if (!g.parent.empty()) return Ok{};  // an instance: no tree of its own
    what_ = "a grid's tree";
    half_ = g.half;
    if (!skip(m->second)) return failed();
    // The root: buffer count, background, tile and child counts, the tiles
    // (coordinates, value, active flag: 17 bytes) and the children, each
    // its coordinates and a 32^3 internal node. OpenVDB reads as many
    // entries as the counts say, even past the end, so they must fit.
    u32(), u32();
    const uint64_t tiles = u32(), children = u32();
    if (!ok_ || tiles * 17 + children * 12 > g.blocks - std::min(g.blocks, pos_)) return failed();
    if (!skip(tiles * 17)) return failed();
    std::vector<Mask> leaves;
    std::array<int32_t, 3> previous{};
    for (uint64_t c = 0; c < children; ++c) {
      std::array<int32_t, 3> origin{};
      if (!bytes(origin.data(), 12)) return failed();
      // OpenVDB keeps the children in a map and reads their data in its
      // order: in file order only if the coordinates increase.
      if (c > 0 && !(previous < origin))
        return Error(where_, "", "not a readable OpenVDB file: a grid's root children are out of order or repeated");
      previous = origin;
      if (!internalNode(5, leaves)) return failed();
    }
    if (pos_ != g.blocks) return failed();
    what_ = "a grid's leaf data";
    const Mask empty;
    for (const Mask& topology : leaves) {
      Mask mask(64);
      if (!bytes(mask.data(), 64)) return failed();
      // OpenVDB uses the topology's mask where it can seek, this one where
      // it cannot: the two must agree for the walk to be OpenVDB's.
      if (mask != topology)
        return Error(where_, "", "not a readable OpenVDB file: a leaf's mask differs between the topology and the data");
      if (!values(512, mask)) return failed();
    }
    if (pos_ != g.end) return failed();
    return Ok{};
  }

  // An internal node of 2^(3 log2) entries: child mask, value mask, its
  // values, then its children (32^3 nodes hold 16^3 nodes, which hold leaves
  // whose topology is their 512-bit value mask).
  bool internalNode(int log2, std::vector<Mask>& leaves) {
    const uint32_t entries = 1u << (3 * log2);
    Mask childMask(entries / 8), valueMask(entries / 8);
    if (!bytes(childMask.data(), childMask.size()) || !bytes(valueMask.data(), valueMask.size())) return false;
    if (!values(entries, valueMask)) return false;
    for (uint32_t i = 0; i < entries && ok_; ++i) {
      if (!(childMask[i / 8] & (1u << (i % 8)))) continue;
      if (log2 == 5) {
        if (!internalNode(4, leaves)) return false;
      } else {
        Mask leaf(64);
        if (!bytes(leaf.data(), 64)) return false;
        leaves.push_back(std::move(leaf));
      }
    }
    return ok_;
  }

  // io::readCompressedValues for float values: a flag saying which inactive
  // values are stored (none, one or two floats, a selection mask), then the
  // values: all of them, or with mask compression only the active ones,
  // as floats or halves, raw or in one zip or blosc block.
  bool values(uint32_t count, const Mask& valueMask) {
    uint8_t flag = 0;
    if (!bytes(&flag, 1)) return false;
    if ((flag == 2 || flag == 4 || flag == 5) && !skip(4)) return false;
    if (flag == 5 && !skip(4)) return false;
    if ((flag == 3 || flag == 4 || flag == 5) && !skip(count / 8)) return false;
    uint64_t stored = count;
    if ((compression_ & openvdb::io::COMPRESS_ACTIVE_MASK) && flag != 6) {
      stored = 0;
      for (uint8_t b : valueMask) stored += uint64_t(std::popcount(b));
    }
    if (half_ && stored == 0) return true;  // halves: nothing stored for no values
    return block(stored * (half_ ? 2 : 4));
  }

  // io::readData: raw, or an int64 size then that many bytes (a size of
  // -n: n raw bytes, which must be the bytes expected; a blosc block's own
  // header must agree with both sizes, as blosc trusts it).
  bool block(uint64_t expected) {
    if (!(compression_ & (openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ZIP))) return skip(expected);
    const int64_t n = i64();
    if (!ok_) return false;
    if (n <= 0) return uint64_t(-(n + 1)) + 1 == expected && skip(expected);
    if (uint64_t(n) > size_ - pos_) return ok_ = false;
    if (compression_ & openvdb::io::COMPRESS_BLOSC) {
      // version, format, flags, type size, uncompressed bytes, block size, compressed bytes
      uint8_t head[16];
      if (n < 16 || !bytes(head, 16)) return ok_ = false;
      uint32_t nbytes = 0, cbytes = 0;
      std::memcpy(&nbytes, head + 4, 4);
      std::memcpy(&cbytes, head + 12, 4);
      if (nbytes != expected || cbytes != uint64_t(n)) return ok_ = false;
      return skip(uint64_t(n) - 16);
    }
    return skip(uint64_t(n));
  }

  // count, then (name, type name, value size, value) each
  bool metaMap() {
    const uint32_t count = u32();
    if (!ok_ || count > (size_ - pos_) / 12) return ok_ = false;
    for (uint32_t i = 0; i < count && ok_; ++i) {
      std::string type;
      if (!text(1 << 16) || !text(256, &type)) return ok_ = false;
      const uint32_t valueSize = u32();
      const uint64_t valueStart = pos_;
      if (!ok_ || valueSize > size_ - pos_) return ok_ = false;
      // Fixed-size types are read by their size whatever the file says, so
      // a wrong size would make OpenVDB read on into the next entry.
      static const std::map<std::string, uint32_t> fixed = {
          {"bool", 1},   {"int32", 4},  {"int64", 8},   {"float", 4},  {"double", 8},  {"vec2i", 8},
          {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12},  {"vec3s", 12}, {"vec3d", 24},  {"vec4i", 16},
          {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64},  {"mat4d", 128}};
      if (const auto it = fixed.find(type); it != fixed.end() && it->second != valueSize) return ok_ = false;
      if (type == "__delayedload" && valueSize > 0 && !delayedLoadTable(valueStart + valueSize)) return ok_ = false;
      if (!seek(valueStart + valueSize)) return ok_ = false;
    }
    return ok_;
  }

  // io::DelayedLoadMetadata::readValue: a leaf count, then the leaves' mask
  // bytes and their compressed sizes (8 bytes each), each part a byte count
  // then a blosc block of that many bytes, or (a count of 0) the values raw;
  // a count of 0xffffffff: no sizes. OpenVDB reads what those counts say,
  // past the value's end if they say so, and allocates what a blosc
  // header says: every part must lie inside the value, the blosc headers
  // agree with the counts, and the leaf count be one the bytes can hold.
  bool delayedLoadTable(uint64_t end) {
    const uint32_t leaves = u32();
    if (!ok_ || uint64_t(leaves) > 1100 * (end - std::min(end, pos_)) + 64) return ok_ = false;
    auto part = [&](uint64_t elementBytes, bool mayBeAbsent) {
      const uint32_t n = u32();
      if (!ok_) return false;
      if (mayBeAbsent && n == 0xffffffffu) return true;
      const uint64_t raw = uint64_t(leaves) * elementBytes;
      if (n == 0) return raw <= end - std::min(end, pos_) && skip(raw);
      uint8_t head[16];
      if (n < 16 || n > end - std::min(end, pos_) || !bytes(head, 16)) return ok_ = false;
      uint32_t nbytes = 0, cbytes = 0;
      std::memcpy(&nbytes, head + 4, 4);
      std::memcpy(&cbytes, head + 12, 4);
      // OpenVDB pads blocks of under 128 bytes to 128 before compressing
      // (points/StreamCompression.h, BLOSC_PAD_BYTES).
      if (nbytes < raw || nbytes > std::max<uint64_t>(raw, 128) || cbytes != n) return ok_ = false;
      return skip(n - 16);
    };
    return part(1, false) && part(8, true) && pos_ <= end;
  }

  Error failed() const {
    return Error(where_, "", std::string("not a readable OpenVDB file: ") + what_ +
                                 " is truncated or holds a length beyond the file's end");
  }
  bool bytes(void* out, uint64_t n) {
    if (!ok_ || n > size_ - pos_) return ok_ = false;
    in_.read(static_cast<char*>(out), std::streamsize(n));
    pos_ += n;
    return ok_ = bool(in_);
  }
  uint32_t u32() {
    uint32_t v = 0;
    bytes(&v, 4);
    return v;
  }
  int64_t i64() {
    int64_t v = 0;
    bytes(&v, 8);
    return v;
  }
  bool seek(uint64_t to) {
    if (!ok_ || to > size_) return ok_ = false;
    in_.seekg(std::streamoff(to));
    pos_ = to;
    return ok_ = bool(in_);
  }
  bool skip(uint64_t n) { return ok_ && n <= size_ - pos_ && seek(pos_ + n); }
  // A length-prefixed string, which must fit the file (and the limit).
  bool text(uint64_t limit, std::string* out = nullptr) {
    const uint32_t n = u32();
    if (!ok_ || n > limit || n > size_ - pos_) return ok_ = false;
    if (!out) return skip(n);
    out->resize(n);
    return bytes(out->data(), n);
  }

  std::string where_;
  std::ifstream in_;
  uint64_t size_ = 0, pos_ = 0;
  bool ok_ = true;
  const char* what_ = "the header";
  uint32_t compression_ = 0;  // the grid's io::COMPRESS_* flags
  bool half_ = false;         // the grid's floats stored as halves
};

// Which grid to import: the one named, else one called "density", else the
// first fog volume, else the first float grid (a level set is converted).
struct GridChoice {
  std::string name;
  bool levelSet = false;
};

}  // namespace

Result<std::shared_ptr<CloudField>> importVdbCloud(const std::filesystem::path& file, const VdbImportParams& params) {
  initializeOpenVdb();
  const std::string where = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) return Error(where, "", "no such file");
  openvdb::FloatGrid::Ptr grid;
  std::vector<std::string> names;
  std::vector<std::string> floatGrids;
  GridChoice choice;
  if (Status valid = VdbWalk(file).check(); !valid) return valid.error();
  try {
    AddressSpaceGuard guard(file);
    openvdb::io::File f(where);
    // Opening reads the grids' descriptors and metadata only; the chosen
    // grid's tree is read whole by readGrid, here, inside the guard (with
    // delayed loading its leaves would be read later, at first touch).
    f.open(false);
    for (auto it = f.beginName(); it != f.endName(); ++it) names.push_back(it.gridName());
    std::string fog, firstFloat;
    for (const std::string& name : names) {
      const openvdb::GridBase::Ptr meta = f.readGridMetadata(name);
      if (!meta->isType<openvdb::FloatGrid>()) {
        if (name == params.gridName)
          return Error(where, name, "grid '" + name + "' holds " + meta->valueType() + " values, not float");
        continue;
      }
      floatGrids.push_back(name);
      if (firstFloat.empty()) firstFloat = name;
      if (fog.empty() && meta->getGridClass() == openvdb::GRID_FOG_VOLUME) fog = name;
    }
    if (!params.gridName.empty()) choice.name = std::find(floatGrids.begin(), floatGrids.end(), params.gridName) != floatGrids.end() ? params.gridName : "";
    else if (std::find(floatGrids.begin(), floatGrids.end(), "density") != floatGrids.end()) choice.name = "density";
    else choice.name = fog.empty() ? firstFloat : fog;
    if (!choice.name.empty()) {
      grid = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid(choice.name));
      choice.levelSet = grid && grid->getGridClass() == openvdb::GRID_LEVEL_SET;
    }
    f.close();
  } catch (const std::bad_alloc&) {
    return Error(where, "", "not a readable OpenVDB file: reading it asks for more memory than a file of its size can "
                            "hold, or than the limit of " + formatBytes(memoryLimit()) + " (--memory-limit)");
  } catch (const std::exception& e) {
    return Error(where, "", std::string("not a readable OpenVDB file: ") + e.what());
  }
  if (!grid) {
    std::string list;
    for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
    if (!params.gridName.empty()) return Error(where, "", "no float grid named '" + params.gridName + "' (grids: " + list + ")");
    return Error(where, "", "no float grid in the file (grids: " + (list.empty() ? std::string("none") : list) + ")");
  }
  {
    std::string others;
    for (const std::string& n : names)
      if (n != choice.name) others += (others.empty() ? "" : ", ") + n;
    logInfo(where + ": using grid '" + choice.name + "'" + (choice.levelSet ? " (a level set: inside is dense)" : "") +
            (others.empty() ? "" : "; also in the file: " + others + " (choose with \"grid\")"));
  }
  const std::string gridName = grid->getName();
  if (!grid->transform().isLinear()) return Error(where, gridName, "the grid's transform is not linear");
  const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
  if (box.empty()) return Error(where, gridName, "the grid has no active voxels");

  // World bounds of the active voxels (voxel centres sit on integer coordinates).
  vec3 lo(INFINITY), hi(-INFINITY);
  for (int c = 0; c < 8; ++c) {
    const openvdb::Vec3d corner((c & 1) ? box.max().x() + 0.5 : box.min().x() - 0.5,
                                (c & 2) ? box.max().y() + 0.5 : box.min().y() - 0.5,
                                (c & 4) ? box.max().z() + 0.5 : box.min().z() - 0.5);
    const openvdb::Vec3d w = grid->transform().indexToWorld(corner);
    lo = glm::min(lo, vec3(float(w.x()), float(w.y()), float(w.z())));
    hi = glm::max(hi, vec3(float(w.x()), float(w.y()), float(w.z())));
  }
  for (int a = 0; a < 3; ++a)
    if (!(std::abs(lo[a]) <= kMaxCoordinate && std::abs(hi[a]) <= kMaxCoordinate))
      return Error(where, gridName, "the grid's active voxels reach beyond 1e9 m (or its transform is not finite)");
  const vec3 extent = hi - lo;
  const float longest = std::max({extent.x, extent.y, extent.z});
  if (!(longest > 0.0f)) return Error(where, gridName, "the grid's active voxels have no extent");
  const float cell = params.cellSize > 0.0f ? params.cellSize : longest / float(std::max(params.maxCells, 2));
  glm::ivec3 cells;
  for (int a = 0; a < 3; ++a) {
    const double n = std::ceil(double(extent[a]) / double(cell) - 1e-4);
    if (!(n <= 4096.0))
      return Error(where, gridName, "cellSize " + std::to_string(cell) + " gives more than 4096 cells on an axis");
    cells[a] = std::max(2, int(n));
  }
  // Octree roots: the largest power of two (up to 64 cells) the shortest axis holds.
  int level = 1;
  while (level < 6 && (2 << level) <= std::min({cells.x, cells.y, cells.z})) ++level;
  const int root = 1 << level;
  for (int a = 0; a < 3; ++a) cells[a] = (cells[a] + root - 1) / root * root;
  Result<std::shared_ptr<CloudField>> created =
      CloudField::create(cells + 1, cell, file.filename().string() + " (" + gridName + ")");
  if (!created) return created;
  std::shared_ptr<CloudField> field = *created;
  const vec3 centre = 0.5f * (lo + hi);
  const glm::ivec3 n = field->dims();
  const bool levelSet = choice.levelSet;
  const float voxel = float(grid->voxelSize()[0]);
  std::vector<float>& density = field->density();
  parallelFor(0, n.z, 1, [&](IndexRange r) {
    openvdb::FloatGrid::ConstAccessor acc = grid->getConstAccessor();
    for (int k = r.begin(); k != r.end(); ++k)
      for (int j = 0; j < n.y; ++j)
        for (int i = 0; i < n.x; ++i) {
          const vec3 w = centre + (vec3(float(i), float(j), float(k)) - 0.5f * vec3(n - 1)) * cell;
          const openvdb::Vec3d idx = grid->transform().worldToIndex(openvdb::Vec3d(w.x, w.y, w.z));
          const float v = openvdb::tools::BoxSampler::sample(acc, idx);
          // A level set's signed distance (world units) becomes density 1
          // inside and 0 outside, ramped across one voxel at the surface.
          const float d = levelSet ? std::clamp(0.5f - v / voxel, 0.0f, 1.0f) : v;
          density[field->index(i, j, k)] = std::isfinite(d) ? std::max(d, 0.0f) : 0.0f;
        }
  });
  field->updateRanges();
  if (!(field->maxDensity() > 0.0f)) return Error(where, gridName, "the grid holds no positive density");
  return field;
}

Status writeVdbCloud(const CloudField& field, const std::filesystem::path& file) {
  initializeOpenVdb();
  try {
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(double(field.cellSize())));
    openvdb::FloatGrid::Accessor acc = grid->getAccessor();
    const glm::ivec3 n = field.dims();
    for (int k = 0; k < n.z; ++k)
      for (int j = 0; j < n.y; ++j)
        for (int i = 0; i < n.x; ++i) {
          const float v = field.density()[field.index(i, j, k)];
          if (v > 0.0f) acc.setValue(openvdb::Coord(i, j, k), v);
        }
    openvdb::io::File out(file.string());
    out.write({grid});
    out.close();
  } catch (const std::exception& e) {
    return Error(file.string(), "", std::string("cannot write: ") + e.what());
  }
  return Ok{};
}

}  // namespace nimbus
