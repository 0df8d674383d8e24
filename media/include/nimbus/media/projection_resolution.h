// The resolution a projecting medium (ground fog, clouds) is rasterised at.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace nimbus {

// How finely a projecting medium (fog, clouds) is rasterised: at the
// image's resolution, or at half or a quarter of it per axis, upsampled by
// depth (ProjectionBuffer). The fragments fall with the square of the
// factor; the error is measured by `nimbus accuracy` (knobs fog.resolution,
// cloud.resolution). Where another medium overlaps this one along a pixel's
// ray, the medium answers that pixel from its geometry (PixelRay::alone
// false), at full resolution, whatever this setting.
enum class ProjectionResolution { Full = 1, Half = 2, Quarter = 4 };

// Scene-file names: "full", "half", "quarter".
inline const std::vector<std::pair<std::string, ProjectionResolution>>& projectionResolutionNames() {
  static const std::vector<std::pair<std::string, ProjectionResolution>> names = {
      {"full", ProjectionResolution::Full}, {"half", ProjectionResolution::Half}, {"quarter", ProjectionResolution::Quarter}};
  return names;
}

}  // namespace nimbus
