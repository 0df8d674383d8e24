// glTF 2.0 through tinygltf: .gltf with external or embedded (data: URI)
// buffers and images, and .glb. Nodes are flattened into MeshAsset instances
// (transforms composed down the hierarchy; a mesh used by several nodes is
// stored once). Triangle primitives only; base-colour factor, base-colour
// texture (TEXCOORD_0), emissive factor and texture, and COLOR_0 are kept.
// Extensions implemented: KHR_texture_transform (on both textures) and
// KHR_materials_emissive_strength. A file that requires any other is
// refused naming it; one that only uses another gets a warning. Malformed files (bad JSON,
// out-of-range accessors or indices, missing buffers) are errors naming the
// file and the glTF object, never crashes.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "nimbus/engine/mesh.h"
#include "nimbus/engine/result.h"

namespace nimbus {

Result<std::shared_ptr<MeshAsset>> loadGltf(const std::filesystem::path& file);

// `bytes` holds a .gltf (JSON) or .glb file; external URIs resolve against baseDir.
Result<std::shared_ptr<MeshAsset>> loadGltfFromMemory(const std::string& bytes, const std::string& name,
                                                      const std::filesystem::path& baseDir = {});

// Writes the asset as a self-contained .gltf (embedded buffers and images) or
// as .glb, by the file's extension.
Status writeGltf(const MeshAsset& asset, const std::filesystem::path& file);

}  // namespace nimbus
