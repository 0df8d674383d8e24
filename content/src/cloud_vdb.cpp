// OpenVDB import and export of cloud fields (kept in one file: the OpenVDB
// headers are heavy).
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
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

// The parts of a .vdb that OpenVDB reads when it opens a file and a grid's
// metadata (header, file metadata, grid descriptors, each grid's metadata),
// walked first with every length checked against the file: OpenVDB would
// allocate whatever a corrupt length says. The layout is OpenVDB's
// io::File / io::Archive format (versions 213 to 224).
Status checkVdbContainer(const std::filesystem::path& file) {
  const std::string where = file.string();
  std::ifstream in(file, std::ios::binary);
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(file, ec);
  if (!in || ec) return Error(where, "", "cannot read the file");
  uint64_t pos = 0;
  bool ok = true;
  auto bytes = [&](void* out, uint64_t n) {
    if (!ok || n > size - pos) return ok = false;
    in.read(static_cast<char*>(out), std::streamsize(n));
    pos += n;
    return ok = bool(in);
  };
  auto u32 = [&] {
    uint32_t v = 0;
    bytes(&v, 4);
    return v;
  };
  auto i64 = [&] {
    int64_t v = 0;
    bytes(&v, 8);
    return v;
  };
  auto seek = [&](uint64_t to) {
    if (!ok || to > size) return ok = false;
    in.seekg(std::streamoff(to));
    pos = to;
    return ok = bool(in);
  };
  auto skip = [&](uint64_t n) { return n <= size - pos && seek(pos + n); };
  auto text = [&](uint64_t limit) {  // a length-prefixed string, which must fit the file
    const uint32_t n = u32();
    return ok && n <= limit && skip(n);
  };
  auto metaMap = [&] {  // count, then (name, type name, value size, value) each
    const uint32_t count = u32();
    if (!ok || count > (size - pos) / 12) return ok = false;
    for (uint32_t i = 0; i < count && ok; ++i) {
      if (!text(1 << 16)) return ok = false;
      const uint32_t typeLength = u32();
      if (!ok || typeLength > 256) return ok = false;
      std::string type(typeLength, ' ');
      if (!bytes(type.data(), typeLength)) return ok = false;
      const uint32_t valueSize = u32();
      const uint64_t valueStart = pos;
      if (!ok || valueSize > size - pos) return ok = false;
      // Fixed-size types are read by their size whatever the file says, so
      // a wrong size would make OpenVDB read on into the next entry.
      static const std::map<std::string, uint32_t> fixed = {
          {"bool", 1},   {"int32", 4},  {"int64", 8},   {"float", 4},  {"double", 8},  {"vec2i", 8},
          {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12},  {"vec3s", 12}, {"vec3d", 24},  {"vec4i", 16},
          {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64},  {"mat4d", 128}};
      if (const auto it = fixed.find(type); it != fixed.end() && it->second != valueSize) return ok = false;
      // OpenVDB's delayed-load table holds its own counts: a leaf count
      // (the arrays it allocates) and compressed sizes, which must fit the value.
      if (type == "__delayedload" && valueSize >= 8) {
        const uint32_t leaves = u32(), compressed = u32();
        if (!ok || compressed > valueSize || uint64_t(leaves) > 1100 * uint64_t(valueSize) + 64) return ok = false;
      }
      if (!seek(valueStart + valueSize)) return ok = false;
    }
    return ok;
  };
  const char* what = "the header";
  auto failed = [&] {
    return Error(where, "", std::string("not a readable OpenVDB file: ") + what + " is truncated or holds a length beyond the file's end");
  };
  if (i64() != 0x56444220) return Error(where, "", "not an OpenVDB file (no VDB magic number)");
  const uint32_t version = u32();
  if (!ok || version < 213 || version > 299)
    return Error(where, "", "OpenVDB file version " + std::to_string(version) + " is not supported (213 to 299 are)");
  u32(), u32();  // library version
  char offsets = 0;
  bytes(&offsets, 1);
  if (ok && !offsets) return Error(where, "", "written without grid offsets (an OpenVDB file older than 2.0): not supported");
  if (!skip(36)) return failed();  // UUID
  what = "the file metadata";
  if (!metaMap()) return failed();
  what = "the grid descriptors";
  const uint32_t grids = u32();
  if (!ok || grids > 1u << 16) return failed();
  struct GridPlace {
    uint64_t start, blocks;
    bool floatTree;
  };
  std::vector<GridPlace> places;
  for (uint32_t g = 0; g < grids && ok; ++g) {
    if (!text(1 << 16)) return failed();
    const uint32_t typeLength = u32();
    if (!ok || typeLength > 256) return failed();
    std::string type(typeLength, ' ');
    if (!bytes(type.data(), typeLength)) return failed();
    if (!text(1 << 16)) return failed();  // instance parent (versions >= 216)
    const int64_t gridPos = i64(), blockPos = i64(), endPos = i64();
    if (!ok || gridPos < 0 || blockPos < gridPos || endPos < blockPos || uint64_t(endPos) > size) return failed();
    places.push_back({uint64_t(gridPos), uint64_t(blockPos), type == "Tree_float_5_4_3"});
    if (!seek(uint64_t(endPos))) return failed();
  }
  // The bytes of each linear map OpenVDB reads after the map's name
  // (io/Transform, math/Maps: Vec3d and Mat4d members).
  static const std::map<std::string, uint32_t> mapBytes = {
      {"UniformScaleMap", 120}, {"ScaleMap", 120}, {"UniformScaleTranslateMap", 144}, {"ScaleTranslateMap", 144},
      {"TranslationMap", 24},   {"AffineMap", 128}, {"UnitaryMap", 128}};
  for (const GridPlace& g : places) {
    what = "a grid's metadata";
    if (!seek(g.start)) return failed();
    if (version >= 222) u32();  // compression flags
    if (!metaMap()) return failed();
    const uint32_t mapLength = u32();
    if (!ok || mapLength > 256) return failed();
    std::string map(mapLength, ' ');
    if (!bytes(map.data(), mapLength)) return failed();
    if (!g.floatTree) continue;  // only float trees are read
    const auto m = mapBytes.find(map);
    if (m == mapBytes.end()) return Error(where, "", "a grid's transform (" + map + ") is not linear: not supported");
    // The root of the tree's topology: buffer count, background, tile and
    // child counts. OpenVDB reads that many entries (12-byte coordinates
    // and more) even past the end, so they must fit before the leaf data.
    what = "a grid's tree";
    if (!skip(m->second)) return failed();
    u32(), u32();  // buffer count, background
    const uint64_t tiles = u32(), children = u32();
    if (!ok || tiles * 17 + children * 12 > g.blocks - std::min(g.blocks, pos)) return failed();
  }
  return Ok{};
}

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
  if (Status valid = checkVdbContainer(file); !valid) return valid.error();
  try {
    AddressSpaceGuard guard(file);
    openvdb::io::File f(where);
    // Delay-loaded: opening reads the grids' descriptors and metadata only;
    // a grid's tree is read once it is the one chosen (a corrupt tree of a
    // grid not asked for cannot make OpenVDB allocate gigabytes).
    f.open(true);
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
