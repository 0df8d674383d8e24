#include "nimbus/volumes/volume_grid.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "nimbus/engine/memory_budget.h"

namespace nimbus {

const char* voxelTypeName(VoxelType t) {
  switch (t) {
    case VoxelType::UInt8: return "uint8";
    case VoxelType::UInt16: return "uint16";
    case VoxelType::Int16: return "int16";
    case VoxelType::Float32: return "float32";
  }
  return "?";
}

Result<std::shared_ptr<VolumeGrid>> VolumeGrid::create(glm::ivec3 dims, vec3 spacing, VoxelType sourceType,
                                                       std::string source) {
  std::ostringstream d;
  d << dims.x << "x" << dims.y << "x" << dims.z;
  if (dims.x < 2 || dims.y < 2 || dims.z < 2)
    return Error(source, "", "dimensions " + d.str() + ": each must be at least 2");
  const uint64_t n = uint64_t(dims.x) * uint64_t(dims.y) * uint64_t(dims.z);
  if (n > kMaxVoxels)
    return Error(source, "", "dimensions " + d.str() + " are " + std::to_string(n) + " voxels, more than the " +
                                 std::to_string(kMaxVoxels) + " this build accepts");
  if (Status fits = checkMemory({n, sizeof(float)}, "a volume of " + d.str() + " voxels", source); !fits)
    return fits.error();
  if (!(spacing.x > 0 && spacing.y > 0 && spacing.z > 0) || !std::isfinite(spacing.x + spacing.y + spacing.z))
    return Error(source, "", "voxel spacing must be positive and finite");
  auto g = std::make_shared<VolumeGrid>();
  g->dims_ = dims;
  g->maxIndex_ = vec3(dims - 1);
  g->spacing_ = spacing;
  g->sourceType_ = sourceType;
  g->source_ = std::move(source);
  g->values_.assign(size_t(n), 0.0f);
  return g;
}

void VolumeGrid::changed() {
  ++version_;
  changes_.push_back(Change{version_, std::nullopt});
  if (changes_.size() > kChangeHistory) changes_.pop_front();
}

void VolumeGrid::changed(const GridBox& written) {
  ++version_;
  changes_.push_back(Change{version_, GridBox{glm::max(written.lo, glm::ivec3(0)), glm::min(written.hi, dims_ - 1)}});
  if (changes_.size() > kChangeHistory) changes_.pop_front();
}

std::optional<GridBox> VolumeGrid::changedSince(uint64_t version) const {
  if (version > version_) return std::nullopt;  // not a version of this grid
  if (version == version_) return GridBox{};
  // The changes that made versions version + 1 .. version_ must all be recorded.
  if (changes_.empty() || changes_.front().version > version + 1) return std::nullopt;
  GridBox box;
  for (const Change& c : changes_) {
    if (c.version <= version) continue;
    if (!c.written) return std::nullopt;
    box = box.merged(*c.written);
  }
  return box;
}

size_t VolumeGrid::finalize() {
  float lo = INFINITY, hi = -INFINITY;
  for (float v : values_)
    if (std::isfinite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  if (!std::isfinite(lo)) lo = hi = 0.0f;  // nothing finite at all
  size_t bad = 0;
  for (float& v : values_) {
    if (std::isfinite(v)) continue;
    ++bad;
    v = std::isnan(v) ? lo : (v > 0 ? hi : lo);
  }
  min_ = lo;
  max_ = hi;
  return bad;
}

std::pair<float, float> VolumeGrid::robustRange(double lowFraction, double highFraction) const {
  if (!(max_ > min_) || values_.empty()) return {min_, max_};
  // Two passes of 65536-bin histograms: over [min, max], then within the
  // two bins that hold the quantiles, linear within the final bin. Exact to
  // 2^-32 of the range whatever the outliers, two passes over the data.
  constexpr int kBins = 65536;
  const double n = double(values_.size());
  auto binOf = [](double v, double lo, double scale) { return size_t(std::clamp(int((v - lo) * scale), 0, kBins - 1)); };
  // The bin holding the sample of rank `target`, and the count below it.
  auto find = [&](const std::vector<uint64_t>& count, double target, double& below) {
    below = 0.0;
    for (int b = 0; b < kBins; ++b) {
      if (below + double(count[size_t(b)]) >= target && count[size_t(b)] > 0) return b;
      below += double(count[size_t(b)]);
    }
    return kBins - 1;
  };
  const double lo0 = min_, scale0 = double(kBins) / (double(max_) - double(min_));
  std::vector<uint64_t> coarse(kBins, 0);
  for (float v : values_) coarse[binOf(v, lo0, scale0)]++;
  const double targets[2] = {std::clamp(lowFraction, 0.0, 1.0) * n, std::clamp(highFraction, 0.0, 1.0) * n};
  double below[2];
  int bin[2];
  for (int q = 0; q < 2; ++q) bin[q] = find(coarse, targets[q], below[q]);
  std::vector<uint64_t> fine[2] = {std::vector<uint64_t>(kBins, 0), std::vector<uint64_t>(kBins, 0)};
  const double scale1 = scale0 * double(kBins);
  for (float v : values_) {
    const size_t b = binOf(v, lo0, scale0);
    for (int q = 0; q < 2; ++q)
      if (b == size_t(bin[q])) fine[q][binOf(v, lo0 + double(bin[q]) / scale0, scale1)]++;
  }
  float result[2];
  for (int q = 0; q < 2; ++q) {
    double inside = 0.0;
    const int f = find(fine[q], targets[q] - below[q], inside);
    const double here = double(std::max<uint64_t>(fine[q][size_t(f)], 1));
    const double within = std::clamp((targets[q] - below[q] - inside) / here, 0.0, 1.0);
    result[q] = float(lo0 + double(bin[q]) / scale0 + (double(f) + within) / scale1);
    if (double(result[q]) - lo0 < 1.0 / scale1) result[q] = min_;  // in the minimum's own bin: the minimum
    if (double(max_) - double(result[q]) < 1.0 / scale1) result[q] = max_;
  }
  const float lo = std::max(min_, result[0]), hi = std::min(max_, result[1]);
  if (!(hi > lo)) return {min_, max_};  // nearly constant data: the full range
  return {lo, hi};
}

}  // namespace nimbus
