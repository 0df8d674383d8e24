// OpenVDB import and export of cloud fields (kept in one file: the OpenVDB
// headers are heavy).
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "nimbus/content/clouds.h"

namespace nimbus {

namespace {

void initializeOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

}  // namespace

Result<std::shared_ptr<CloudField>> importVdbCloud(const std::filesystem::path& file, const VdbImportParams& params) {
  initializeOpenVdb();
  const std::string where = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) return Error(where, "", "no such file");
  openvdb::FloatGrid::Ptr grid;
  std::vector<std::string> names;
  try {
    openvdb::io::File f(where);
    // Delay-loaded: opening reads the grids' descriptors and metadata only;
    // a grid's tree is read once it is the one chosen (a corrupt tree of a
    // grid not asked for cannot make OpenVDB allocate gigabytes).
    f.open(true);
    for (auto it = f.beginName(); it != f.endName(); ++it) names.push_back(it.gridName());
    for (const std::string& name : names) {
      if (!params.gridName.empty() && name != params.gridName) continue;
      const openvdb::GridBase::Ptr meta = f.readGridMetadata(name);
      if (!meta->isType<openvdb::FloatGrid>()) {
        if (!params.gridName.empty())
          return Error(where, name, "grid '" + name + "' holds " + meta->valueType() + " values, not float");
        continue;
      }
      grid = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid(name));
      break;
    }
    f.close();
  } catch (const std::exception& e) {
    return Error(where, "", std::string("not a readable OpenVDB file: ") + e.what());
  }
  if (!grid) {
    std::string list;
    for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
    if (!params.gridName.empty()) return Error(where, "", "no grid named '" + params.gridName + "' (grids: " + list + ")");
    return Error(where, "", "no float grid in the file (grids: " + (list.empty() ? std::string("none") : list) + ")");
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
  const vec3 extent = hi - lo;
  const float longest = std::max({extent.x, extent.y, extent.z});
  if (!(longest > 0.0f)) return Error(where, gridName, "the grid's active voxels have no extent");
  const float cell = params.cellSize > 0.0f ? params.cellSize : longest / float(std::max(params.maxCells, 2));
  glm::ivec3 cells;
  for (int a = 0; a < 3; ++a) cells[a] = std::max(2, int(std::ceil(extent[a] / cell - 1e-4f)));
  if (std::max({cells.x, cells.y, cells.z}) > 4096)
    return Error(where, gridName, "cellSize " + std::to_string(cell) + " gives more than 4096 cells on an axis");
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
  std::vector<float>& density = field->density();
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z), [&](const tbb::blocked_range<int>& r) {
    openvdb::FloatGrid::ConstAccessor acc = grid->getConstAccessor();
    for (int k = r.begin(); k != r.end(); ++k)
      for (int j = 0; j < n.y; ++j)
        for (int i = 0; i < n.x; ++i) {
          const vec3 w = centre + (vec3(float(i), float(j), float(k)) - 0.5f * vec3(n - 1)) * cell;
          const openvdb::Vec3d idx = grid->transform().worldToIndex(openvdb::Vec3d(w.x, w.y, w.z));
          const float v = openvdb::tools::BoxSampler::sample(acc, idx);
          density[field->index(i, j, k)] = std::isfinite(v) ? std::max(v, 0.0f) : 0.0f;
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
