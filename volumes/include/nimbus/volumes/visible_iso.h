// Interactive isosurface display from potentially visible voxels (paper
// 000, Sec. 4.3).
//
// Preprocessing: segment b = f > threshold. For a view region (the
// principal axis and its sign, and for 24 regions also the signs of the two
// minor direction components), mark voxels recursively front to back:
//   V(i, j, 0) = 1;  V(i, j, k) = 1 if some predecessor (a, b) in slice k-1
//   has V = 1 and b = 0,
// with predecessors {i-1, i, i+1} x {j-1, j, j+1} for 6 regions and the two
// cells on the side the rays come from for 24. Voxels with V = 1 and b = 1
// are extracted (with a shaded normal). Any view inside a region moves its
// discrete rays by at most one cell per slice towards its signs, so the
// first segmented voxel along every ray is extracted: rendering the
// extracted voxels is exactly the first-hit rendering of the whole volume.
//
// Rendering: slices back to front, each extracted voxel painted over its
// pixel of the sheared intermediate image (no z-buffer), then the warp.
// Cutting planes: voxels on the cut side are not drawn; the plane itself is
// drawn as voxels showing the data (grey) where f > roiThreshold. Hidden
// voxels are not extracted, so a cut can only reveal interior surfaces
// through the plane where it shows "air" (the paper's limitation).
#pragma once

#include <memory>
#include <vector>

#include "nimbus/volumes/gradients.h"
#include "nimbus/volumes/shear_warp.h"
#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

struct ViewRegion {
  int axis = 2;            // principal axis
  bool positive = true;    // the view travels towards +axis
  int signA = 0, signB = 0;  // 24 regions: signs of the minor components (0 for 6 regions)
  bool operator==(const ViewRegion&) const = default;
};

class VisibleIsoSurface {
 public:
  VisibleIsoSurface(std::shared_ptr<const VolumeGrid> grid, float threshold, bool twentyFourRegions,
                    GradientEstimator gradient = GradientEstimator::CentralDifferences);

  static ViewRegion regionOf(const vec3& directionIndex, bool twentyFour);
  const std::vector<ViewRegion>& regions() const { return regions_; }
  size_t extractedCount(const ViewRegion& r) const;
  size_t segmentedCount() const { return segmented_; }

  // Orthographic image (colour, alpha 1 where a voxel is drawn, depth of
  // the drawn voxel). `allVoxels` paints every segmented voxel instead of
  // the extracted ones: the brute-force reference.
  ShearWarpImage render(const OrthoView& view, const std::vector<CuttingPlane>& planes, float roiThreshold,
                        bool allVoxels = false) const;

 private:
  struct Voxel {
    uint16_t a, b;   // in-slice coordinates for the region's axis
    uint16_t k;      // slice
    vec3 normal;     // volume space, unit
  };
  struct Extracted {
    ViewRegion region;
    std::vector<Voxel> voxels;  // sorted by slice
  };
  void extract(const ViewRegion& r, const std::vector<uint8_t>& segmented, const GradientVolume& g);

  std::shared_ptr<const VolumeGrid> grid_;
  float threshold_;
  std::vector<ViewRegion> regions_;
  std::vector<Extracted> extracted_;
  std::vector<Voxel> all_[3];  // every segmented voxel, per axis (the reference)
  size_t segmented_ = 0;
};

}  // namespace nimbus
