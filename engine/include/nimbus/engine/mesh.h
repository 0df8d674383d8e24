// Triangle meshes, materials and textures: the engine's surface vocabulary.
//
// A MeshAsset keeps glTF's instancing: meshes (triangle lists in their own
// space), materials, and instances that place a mesh with a transform in the
// asset's space. Loaders (gltf.h) and generators (primitives.h) produce
// MeshAssets; the Mesh component holds a shared, immutable one.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/math.h"

namespace nimbus {

// An 8-bit RGBA image holding sRGB-encoded colour and linear alpha (glTF's
// base-colour convention). Row 0 is the top of the image; uv (0,0) is its
// top-left corner (glTF).
struct Texture {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgba;  // width * height * 4

  // Bilinear lookup with repeat wrapping; returns linear RGB and alpha.
  vec4 sample(vec2 uv) const;
};

struct Material {
  std::string name;
  vec4 baseColorFactor{1.0f};  // linear RGBA
  std::shared_ptr<const Texture> baseColorTexture;
  // glTF KHR_texture_transform: the texture is sampled at
  // baseColorUvTransform * (u, v, 1) (identity without the extension).
  glm::mat3 baseColorUvTransform{1.0f};
  // Emitted radiance added to the reflected light (linear RGB, in the
  // renderer's radiance units, where the sky's zenith is about its
  // intensity): glTF's emissiveFactor times KHR_materials_emissive_strength,
  // times the emissive texture when there is one.
  vec3 emissive{0.0f};
  std::shared_ptr<const Texture> emissiveTexture;
  glm::mat3 emissiveUvTransform{1.0f};
};

// glTF KHR_texture_transform's uv matrix: scale, then rotate the UVs by
// `rotation` radians counter-clockwise, then offset. The extension's GLSL
// listing has the rotation's sign the other way round from its own prose
// and example (the lower-left quadrant rotated clockwise); this follows the
// example, as the Khronos sample TextureTransformTest and the known
// implementations do: u' = cos r * u + sin r * v, v' = -sin r * u + cos r * v.
glm::mat3 textureTransform(vec2 offset, float rotation, vec2 scale);

struct TriangleMesh {
  std::string name;
  std::vector<vec3> positions;
  std::vector<vec3> normals;  // empty or one per position
  std::vector<vec2> uvs;      // empty or one per position
  std::vector<vec4> colors;   // empty or one per position (linear RGBA, glTF COLOR_0)
  std::vector<uint32_t> indices;  // three per triangle
  int material = -1;              // index into MeshAsset::materials, -1 for the default

  size_t triangleCount() const { return indices.size() / 3; }
  Aabb bounds() const;
};

struct MeshInstance {
  uint32_t mesh = 0;        // index into MeshAsset::meshes
  mat4 transform{1.0f};     // mesh space -> asset space
};

struct MeshAsset {
  std::string name;    // for messages and `nimbus info`
  std::string source;  // file it came from, or "primitive:<kind>"
  // Replaced often (terrain tiles): the surface pass builds its BVH fast
  // (lower quality) instead of well.
  bool dynamic = false;
  std::vector<TriangleMesh> meshes;
  std::vector<Material> materials;
  std::vector<MeshInstance> instances;

  size_t triangleCount() const;  // over all instances
  Aabb bounds() const;           // in asset space
};

// The material used for a mesh whose material index is -1.
const Material& defaultMaterial();

// Whether world point p lies inside the asset placed by assetToWorld: the
// parity of the asset's triangles crossed by the vertical ray upwards from p
// (odd: inside a closed mesh, or under an open sheet such as a ground mesh).
// Exact for points off the triangles' planes; O(triangles) after a
// bounding-box test per instance, meant for checks, not for rendering.
bool meshContainsPoint(const MeshAsset& asset, const mat4& assetToWorld, const vec3& p);

}  // namespace nimbus
