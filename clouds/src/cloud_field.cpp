#include "nimbus/clouds/cloud_field.h"

#include <cmath>

#include <numeric>

#include "nimbus/engine/memory_budget.h"

namespace nimbus {

Result<std::shared_ptr<CloudField>> CloudField::create(glm::ivec3 dims, float cellSize, std::string source) {
  const glm::ivec3 cells = dims - 1;
  if (cells.x < 2 || cells.y < 2 || cells.z < 2)
    return Error(source, "", "a cloud lattice needs at least 3 points per axis");
  const uint64_t points = uint64_t(dims.x) * uint64_t(dims.y) * uint64_t(dims.z);
  if (points > (uint64_t(1) << 31)) return Error(source, "", "the cloud lattice has too many points (" + std::to_string(points) + ")");
  if (!(cellSize > 0.0f) || !std::isfinite(cellSize)) return Error(source, "", "cell size must be positive");
  // Density and light, the entity's lit copy of both, and the C-LOD's arrays.
  if (Status fits = checkMemory({points, 6 * sizeof(float)},
                                "a cloud lattice of " + std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" +
                                    std::to_string(dims.z) + " points",
                                source);
      !fits)
    return fits.error();
  const int g = std::gcd(std::gcd(cells.x, cells.y), cells.z);
  int level = 0;
  while (((g >> level) & 1) == 0) ++level;
  if (level < 1)
    return Error(source, "", "each axis needs 2^L k + 1 points for a common L >= 1 (got " + std::to_string(dims.x) + "x" +
                                 std::to_string(dims.y) + "x" + std::to_string(dims.z) + ")");
  auto f = std::make_shared<CloudField>();
  f->dims_ = dims;
  f->rootLevel_ = std::min(level, 12);
  f->cellSize_ = cellSize;
  f->source_ = std::move(source);
  f->density_.assign(size_t(points), 0.0f);
  f->light_.assign(size_t(points), 0.0f);
  return f;
}

size_t CloudField::updateRanges() {
  maxDensity_ = 0.0f;
  maxLight_ = 0.0f;
  size_t replaced = 0;
  for (float& v : density_) {
    if (!(std::abs(v) <= kMaxRadiometric)) {  // NaN, infinite or absurd
      v = 0.0f;
      ++replaced;
    }
    maxDensity_ = std::max(maxDensity_, v);
  }
  for (float& v : light_) {
    if (!std::isfinite(v)) v = 0.0f;
    maxLight_ = std::max(maxLight_, v);
  }
  touch();
  return replaced;
}

float CloudField::sampleDensity(const vec3& p) const {
  const vec3 q = glm::clamp(p, vec3(0.0f), vec3(dims_ - 1));
  const glm::ivec3 i0 = glm::min(glm::ivec3(q), dims_ - 2);
  const vec3 t = q - vec3(i0);
  const size_t sy = size_t(dims_.x), sz = size_t(dims_.x) * size_t(dims_.y);
  const float* v = &density_[index(i0)];
  const float c00 = v[0] + t.x * (v[1] - v[0]), c10 = v[sy] + t.x * (v[sy + 1] - v[sy]);
  const float c01 = v[sz] + t.x * (v[sz + 1] - v[sz]), c11 = v[sz + sy] + t.x * (v[sz + sy + 1] - v[sz + sy]);
  const float c0 = c00 + t.y * (c10 - c00), c1 = c01 + t.y * (c11 - c01);
  return c0 + t.z * (c1 - c0);
}

}  // namespace nimbus
