// The Cloud component (paper 004, Secs. 2-5): a CloudField placed by the
// entity's Transform, simplified by the C-LOD octree every frame and drawn
// by pre-integrated projected tetrahedra (or by exact per-pixel integration
// over the same tetrahedra).
//
// Optical model (Sec. 5.1): the table is indexed by the light intensity g
// at the segment's ends, colour = g x chromaticity, the chromaticity ramping
// from darkColor (g = 0, shadowed cloud lit by the blue sky) to brightColor
// (g = 1), at a constant extinction; the segment's length is scaled by the density,
// l' = l * k with k = max(f - f0, 0) / (f_max - f0), so opacity follows
// the density and colour follows the light; densities at or below f0
// (densityThreshold x f_max) are empty, which lets the zero-opacity test
// cull thin regions.
#pragma once

#include <memory>

#include "nimbus/engine/math.h"
#include "nimbus/clouds/cloud_field.h"
#include "nimbus/clouds/cloud_lod.h"
#include "nimbus/media/projection_resolution.h"

namespace nimbus {

enum class CloudLighting {
  Paper,             // 004 Sec. 5.2: g = ambient + diffuse max(n . l, 0), n = -grad f / |grad f|
  SingleScattering,  // g = ambient + (1 - ambient) x sun transmittance through the density
};

enum class CloudRenderMode {
  Projected,  // software projected tetrahedra (Shirley-Tuchman) with the 3D table
  RayCast,    // exact: per-pixel ray integration through the same tetrahedra and table
  Reference,  // the full-resolution lattice (no LOD, no morphing), ray integration
};

struct Cloud {
  static constexpr const char* kName = "cloud";
  std::shared_ptr<CloudField> field;
  CloudLodParams lod;
  CloudLighting lighting = CloudLighting::SingleScattering;
  CloudRenderMode render = CloudRenderMode::Projected;
  float extinction = 0.02f;        // per metre at the maximum density
  float densityThreshold = 0.05f;  // fraction of the maximum density below which the cloud is empty
  bool zeroOpacityTest = true;     // cull leaves and tetrahedra that cannot absorb (exact; a speed knob)
  float terminationTransmittance = 1.0f / 512.0f;  // stop a pixel once this little light gets through; 0 disables
  float ambient = 0.3f;            // share of the light that does not depend on the sun
  vec3 darkColor{0.72f, 0.80f, 0.95f};   // chromaticity of shadowed cloud
  vec3 brightColor{1.0f, 0.98f, 0.95f};  // chromaticity of sunlit cloud
  int tableValues = 64;    // the 3D table: light values x ...
  int tableLengths = 128;  // ... x lengths (004: 64 x 64 x 128)
  ProjectionResolution resolution = ProjectionResolution::Half;  // projected mode (accuracy.md)
};

// Lighting of a field for a sun direction given in the field's index space
// (unit, pointing towards the sun): fills field.light with g in [0, 1].
// Paper: O(N) central differences. Single scattering: O(N) slice-by-slice
// propagation of the sun's transmittance away from the sun (each point takes
// the transmittance of the point one slice towards the sun, bilinearly in
// that slice, times the attenuation of the step); `extinctionPerCell` is the
// extinction at k = 1 times the cell size.
void lightCloudPaper(CloudField& field, const vec3& towardsSun, float ambient);
void lightCloudSingleScattering(CloudField& field, const vec3& towardsSun, float ambient, float extinctionPerCell,
                                float densityThreshold);

}  // namespace nimbus
