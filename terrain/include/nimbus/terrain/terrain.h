// Terrain and GroundFog components (scene keys "terrain" and "groundFog").
//
// A Terrain places a height field (height_field.h) with its minimum corner
// at the entity's Transform position minus half the extent in x and z
// (the field is centred on the position; translation only). Every frame the
// C-LOD mesh (terrain_lod.h) is refined for the camera and handed to the
// opaque pass as tiles (one Embree BVH each, rebuilt only when the tile
// changed). Vertex positions are relative to their tile's corner, and the
// tile's translation is applied by the instance, so geometry keeps its
// precision far from the world origin.
//
// A GroundFog on the same entity fills a layer of the given thickness above
// the ground (paper 004 Sec. 6): every terrain triangle carries a vertical
// prism up to the fog top, split into 3 tetrahedra (conforming: each quad
// face is split from its lower-numbered bottom vertex), rendered with the
// pre-integrated projected tetrahedra of volumes/ (sorted, front to back) or
// with the sort-free emissive model (Eq. 10).
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/view.h"
#include "nimbus/media/projection_resolution.h"
#include "nimbus/terrain/height_field.h"
#include "nimbus/terrain/terrain_lod.h"

namespace nimbus {

struct TerrainMaterial {
  vec3 grass{0.16f, 0.24f, 0.08f};
  vec3 dryGrass{0.34f, 0.30f, 0.16f};
  vec3 rock{0.30f, 0.27f, 0.24f};
  vec3 snow{0.85f, 0.87f, 0.90f};
  float snowLine = 0.78f;   // fraction of the height range above which flat ground is snow
  float rockSlope = 0.55f;  // slopes steeper than this (1 - normal.y, scaled) are rock
};

// Base colour of the ground at a height (fraction of the range) and slope.
vec3 terrainAlbedo(const TerrainMaterial& m, float heightFraction, float normalY);

// How the terrain shadows itself in the sun: shadow rays against its tiles
// (exact for the rendered mesh), or its horizon map towards the sun
// (horizon_map.h: no rays against the terrain; the full-resolution field's
// shadows, built once per sun direction). Other surfaces' shadows on the
// terrain are rays either way.
enum class TerrainShadows { Rays, Horizon };

struct Terrain {
  static constexpr const char* kName = "terrain";
  std::shared_ptr<const HeightField> field;
  // The screen-space error knob: an unrefined node's vertical error seen
  // from the camera subtends at most this many pixels (of the image's
  // vertical resolution at the image centre); converted into Roettger's c.
  float pixelError = 2.0f;
  TerrainLodParams lod;  // accuracy is derived from pixelError every frame
  int tileSize = 256;    // cells per Embree tile (power of two; 256 measured fastest, docs/terrain.md)
  TerrainMaterial material;
  TerrainShadows shadows = TerrainShadows::Horizon;  // docs/terrain.md, "Shadows from a horizon map"
};

enum class FogProfile { Linear, Constant };  // density falls to zero at the top (paper) / constant
// Projected: sorted pre-integrated projected tetrahedra (the default);
// Emissive: the sort-free model of 004 Eq. 10 (cannot interleave with other
// media: where it overlaps one, its whole pixel is composited as one
// homogeneous stretch over its depth range); Exact: every pixel's ray
// crosses the same tetrahedra exactly (the reference, and what the
// projected mode answers where another medium overlaps the fog).
enum class FogRender { Projected, Emissive, Exact };

struct GroundFog {
  static constexpr const char* kName = "groundFog";
  // The fog map, one of: fog filling the valleys up to a height (metres,
  // the terrain's heights), or a raster of thickness (any size, resampled to
  // the terrain's samples, times mapScale metres per stored unit).
  float valleyLevel = 0.0f;
  std::shared_ptr<const HeightField> map;
  float mapScale = 1.0f;
  float extinction = 0.004f;  // per metre at the bottom of the layer
  vec3 bottomColor{0.80f, 0.82f, 0.86f};  // albedo-like colour at the ground ...
  vec3 topColor{0.95f, 0.95f, 0.97f};     // ... and at the top of the layer
  FogProfile profile = FogProfile::Linear;
  FogRender render = FogRender::Projected;
  int tableValues = 64;
  int tableLengths = 64;  // enough: the lookup interpolates colour per unit opacity (preintegration.h)
  float terminationTransmittance = 1.0f / 512.0f;  // projected mode only
  ProjectionResolution resolution = ProjectionResolution::Quarter;  // projected and emissive modes (accuracy.md)
};

// Roettger's c for a pixel budget: an unrefined node's vertical error e
// satisfies e <= l / (C c) (terrain_lod.h); seen from at least
// l (1 - sqrt(2) / (2 C)) away it subtends at most tau pixels when
// c = focal / (tau (C - sqrt(2) / 2)), focal = (height / 2) / tan(fov / 2).
float pixelAccuracy(float pixelError, float minimumAccuracy, int imageHeight, float verticalFovRadians);

// The view's frustum as planes dot(n, p) >= d (near plane and the 4 sides)
// in terrain-local metres, `offset` being the terrain's local origin in the
// world: what the refinement culls with (TerrainCulling::planes).
std::vector<vec4> terrainFrustumPlanes(const CameraView& cam, const vec3& offset);

}  // namespace nimbus

namespace nimbus {
// Height of a terrain's surface at world (x, z), bilinear in its
// full-resolution samples, for a terrain centred on `centre` (its Transform
// position); nullopt outside the field's extent. The rendered C-LOD mesh is
// within the pixel-error bound of it.
std::optional<float> terrainSurfaceHeight(const HeightField& field, const vec3& centre, float x, float z);

// The fog-thickness field of a GroundFog over a terrain (the terrain's size).
std::shared_ptr<HeightField> fogThickness(const HeightField& terrain, const GroundFog& fog);
}  // namespace nimbus
