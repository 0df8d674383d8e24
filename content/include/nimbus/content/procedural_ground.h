// A rolling ground mesh for scenes that need a floor before the C-LOD
// terrain exists: a regular grid displaced by fBm, coloured by height and
// slope (grass, earth, rock) through vertex colours.
#pragma once

#include <memory>

#include "nimbus/engine/mesh.h"

namespace nimbus {

struct GroundParams {
  float sizeMetres = 400.0f;    // square side, centred on the origin
  int cells = 160;              // grid cells per side
  float heightMetres = 10.0f;   // peak-to-mean amplitude of the hills
  float featureMetres = 120.0f; // wavelength of the largest hills
  uint32_t seed = 7;
  vec3 center{0.0f};            // world position of the grid centre (mean height)
};

// Height of the ground above center.y at world (x, z).
float groundHeight(const GroundParams& params, float x, float z);

// The displaced grid in world space (no transform needed).
std::shared_ptr<MeshAsset> makeGroundMesh(const GroundParams& params);

}  // namespace nimbus
