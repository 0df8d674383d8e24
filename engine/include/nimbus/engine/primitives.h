// Procedural meshes in unit sizes, placed and sized by a Transform.
#pragma once

#include <memory>

#include "nimbus/engine/mesh.h"

namespace nimbus {

// Cube [-0.5, 0.5]^3 with per-face normals and uvs.
std::shared_ptr<MeshAsset> makeBoxMesh(const vec4& color);
// Sphere of radius 0.5 centred at the origin; `segments` around the equator.
std::shared_ptr<MeshAsset> makeSphereMesh(const vec4& color, int segments = 48);
// Square [-0.5, 0.5]^2 in the XZ plane facing +Y, split into
// subdivisions x subdivisions quads; uvs span [0, 1].
std::shared_ptr<MeshAsset> makePlaneMesh(const vec4& color, int subdivisions = 1);
// An 8-bit checkerboard texture of cells x cells squares.
std::shared_ptr<Texture> makeCheckerTexture(const vec3& colorA, const vec3& colorB, int cells, int pixelsPerCell = 8);

}  // namespace nimbus
