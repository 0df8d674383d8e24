// tinygltf stays in this file; the rest of the engine sees MeshAsset.
#include "nimbus/engine/gltf.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <nlohmann/json.hpp>
#include <tiny_gltf.h>

#include "nimbus/engine/input_file.h"
#include "nimbus/engine/log.h"

namespace nimbus {

namespace {

struct Loader {
  const tinygltf::Model& model;
  std::string file;
  Error errors;
  MeshAsset* asset = nullptr;
  std::map<std::pair<int, int>, uint32_t> meshIndex;  // (gltf mesh, primitive) -> asset mesh
  std::map<int, std::shared_ptr<const Texture>> textures;

  void fail(const std::string& where, const std::string& message) { errors.add({file, where, message}); }

  // Validated view of an accessor: element i starts at data + i * stride.
  struct View {
    const unsigned char* data = nullptr;
    size_t stride = 0;
    size_t count = 0;
    int componentType = 0;
    int type = 0;
    bool normalized = false;
  };

  bool accessorView(int index, const std::string& where, View& out) {
    if (index < 0 || size_t(index) >= model.accessors.size()) {
      fail(where, "accessor " + std::to_string(index) + " does not exist");
      return false;
    }
    const tinygltf::Accessor& a = model.accessors[size_t(index)];
    const std::string at = "/accessors/" + std::to_string(index);
    if (a.sparse.isSparse) {
      fail(at, "sparse accessors are not supported");
      return false;
    }
    if (a.bufferView < 0 || size_t(a.bufferView) >= model.bufferViews.size()) {
      fail(at, "bufferView " + std::to_string(a.bufferView) + " does not exist");
      return false;
    }
    const tinygltf::BufferView& bv = model.bufferViews[size_t(a.bufferView)];
    if (bv.buffer < 0 || size_t(bv.buffer) >= model.buffers.size()) {
      fail("/bufferViews/" + std::to_string(a.bufferView), "buffer " + std::to_string(bv.buffer) + " does not exist");
      return false;
    }
    const tinygltf::Buffer& buffer = model.buffers[size_t(bv.buffer)];
    const int componentSize = tinygltf::GetComponentSizeInBytes(uint32_t(a.componentType));
    const int components = tinygltf::GetNumComponentsInType(uint32_t(a.type));
    if (componentSize <= 0 || components <= 0) {
      fail(at, "unsupported componentType or type");
      return false;
    }
    const size_t elementSize = size_t(componentSize) * size_t(components);
    const size_t stride = bv.byteStride ? bv.byteStride : elementSize;
    if (stride < elementSize) {
      fail("/bufferViews/" + std::to_string(a.bufferView), "byteStride is smaller than the element size");
      return false;
    }
    const size_t viewEnd = size_t(bv.byteOffset) + size_t(bv.byteLength);
    if (viewEnd > buffer.data.size()) {
      fail("/bufferViews/" + std::to_string(a.bufferView),
           "extends past the end of buffer " + std::to_string(bv.buffer) + " (" + std::to_string(viewEnd) + " > " +
               std::to_string(buffer.data.size()) + " bytes)");
      return false;
    }
    if (a.count > 0) {
      // In 128 bits: a count of 2^62 times a stride wraps in 64.
      const unsigned __int128 last = (unsigned __int128)a.byteOffset +
                                     (unsigned __int128)(a.count - 1) * stride + elementSize;
      if (last > (unsigned __int128)bv.byteLength) {
        fail(at, "accessor of " + std::to_string(a.count) + " elements reads past the end of its bufferView (" +
                     std::to_string(bv.byteLength) + " bytes)");
        return false;
      }
    }
    out.data = buffer.data.data() + bv.byteOffset + a.byteOffset;
    out.stride = stride;
    out.count = a.count;
    out.componentType = a.componentType;
    out.type = a.type;
    out.normalized = a.normalized;
    return true;
  }

  // Reads component c of element i as float (normalised integers mapped to [0,1]).
  static float component(const View& v, size_t i, int c) {
    const unsigned char* p = v.data + i * v.stride;
    switch (v.componentType) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float f;
        std::memcpy(&f, p + 4 * c, 4);
        return f;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return float(p[c]) / (v.normalized ? 255.0f : 1.0f);
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t s;
        std::memcpy(&s, p + 2 * c, 2);
        return float(s) / (v.normalized ? 65535.0f : 1.0f);
      }
      default: return 0.0f;
    }
  }

  bool readFloats(int accessor, const std::string& where, int wantComponents, bool allowNormalized,
                  std::vector<float>& out, size_t& count) {
    View v;
    if (!accessorView(accessor, where, v)) return false;
    const int components = tinygltf::GetNumComponentsInType(uint32_t(v.type));
    const bool okType = v.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT ||
                        (allowNormalized && v.normalized &&
                         (v.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                          v.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT));
    if (!okType || components < wantComponents) {
      fail(where, "unsupported accessor format (need " + std::to_string(wantComponents) + " float components)");
      return false;
    }
    out.resize(v.count * size_t(components));
    for (size_t i = 0; i < v.count; ++i)
      for (int c = 0; c < components; ++c) out[i * size_t(components) + size_t(c)] = component(v, i, c);
    count = v.count;
    for (float f : out) {
      if (!std::isfinite(f)) {
        fail(where, "contains NaN or infinite values");
        return false;
      }
    }
    return true;
  }

  std::shared_ptr<const Texture> texture(int index) {
    auto it = textures.find(index);
    if (it != textures.end()) return it->second;
    std::shared_ptr<const Texture> result;
    const std::string where = "/textures/" + std::to_string(index);
    if (index < 0 || size_t(index) >= model.textures.size()) {
      fail(where, "texture does not exist");
    } else {
      const int source = model.textures[size_t(index)].source;
      if (source < 0 || size_t(source) >= model.images.size()) {
        fail(where, "image " + std::to_string(source) + " does not exist");
      } else {
        const tinygltf::Image& img = model.images[size_t(source)];
        const size_t n = size_t(img.width) * size_t(img.height);
        const int bytesPerComponent = img.bits == 16 ? 2 : 1;
        if (img.width <= 0 || img.height <= 0 || img.component < 1 || img.component > 4 ||
            img.image.size() < n * size_t(img.component) * size_t(bytesPerComponent)) {
          fail("/images/" + std::to_string(source), "image could not be decoded");
        } else {
          auto t = std::make_shared<Texture>();
          t->width = img.width;
          t->height = img.height;
          t->rgba.resize(n * 4);
          for (size_t i = 0; i < n; ++i) {
            uint8_t px[4] = {0, 0, 0, 255};
            for (int c = 0; c < img.component; ++c) {
              const size_t at = (i * size_t(img.component) + size_t(c)) * size_t(bytesPerComponent);
              px[c] = bytesPerComponent == 2 ? img.image[at + 1] : img.image[at];  // little-endian high byte
            }
            if (img.component <= 2) {  // grey or grey + alpha
              const uint8_t a = img.component == 2 ? px[1] : 255;
              px[1] = px[2] = px[0];
              px[3] = a;
            }
            std::memcpy(&t->rgba[i * 4], px, 4);
          }
          result = t;
        }
      }
    }
    textures[index] = result;
    return result;
  }

  // A finite number of a tinygltf extension value, or the fallback when absent.
  std::optional<double> extensionNumber(const tinygltf::Value& v, const char* key, double fallback, const std::string& at) {
    if (!v.Has(key)) return fallback;
    const tinygltf::Value& x = v.Get(key);
    if (!x.IsNumber() || !std::isfinite(x.GetNumberAsDouble()) || std::abs(x.GetNumberAsDouble()) > 1e9) {
      fail(at + "/" + key, "expected a finite number of at most 1e9 in size");
      return std::nullopt;
    }
    return x.GetNumberAsDouble();
  }
  std::optional<vec2> extensionPair(const tinygltf::Value& v, const char* key, vec2 fallback, const std::string& at) {
    if (!v.Has(key)) return fallback;
    const tinygltf::Value& x = v.Get(key);
    if (!x.IsArray() || x.ArrayLen() != 2 || !x.Get(0).IsNumber() || !x.Get(1).IsNumber() ||
        !std::isfinite(x.Get(0).GetNumberAsDouble()) || !std::isfinite(x.Get(1).GetNumberAsDouble()) ||
        std::abs(x.Get(0).GetNumberAsDouble()) > 1e9 || std::abs(x.Get(1).GetNumberAsDouble()) > 1e9) {
      fail(at + "/" + key, "expected two finite numbers of at most 1e9 in size");
      return std::nullopt;
    }
    return vec2(float(x.Get(0).GetNumberAsDouble()), float(x.Get(1).GetNumberAsDouble()));
  }

  // A textureInfo's texture and its KHR_texture_transform (the identity without).
  std::shared_ptr<const Texture> textureInfo(const tinygltf::TextureInfo& info, const std::string& at, glm::mat3& transform) {
    if (info.index < 0) return nullptr;
    int texCoord = info.texCoord;
    auto ext = info.extensions.find("KHR_texture_transform");
    if (ext != info.extensions.end()) {
      const std::string where = at + "/extensions/KHR_texture_transform";
      const tinygltf::Value& v = ext->second;
      const std::optional<vec2> offset = extensionPair(v, "offset", vec2(0.0f), where);
      const std::optional<vec2> scale = extensionPair(v, "scale", vec2(1.0f), where);
      const std::optional<double> rotation = extensionNumber(v, "rotation", 0.0, where);
      const std::optional<double> coord = extensionNumber(v, "texCoord", double(texCoord), where);
      if (!offset || !scale || !rotation || !coord) return nullptr;
      transform = textureTransform(*offset, float(*rotation), *scale);
      texCoord = int(*coord);
    }
    if (texCoord != 0) {
      fail(at, "only TEXCOORD_0 is supported for textures (this one uses TEXCOORD_" + std::to_string(texCoord) + ")");
      return nullptr;
    }
    return texture(info.index);
  }

  void materials() {
    for (size_t i = 0; i < model.materials.size(); ++i) {
      const tinygltf::Material& m = model.materials[i];
      const std::string at = "/materials/" + std::to_string(i);
      Material out;
      out.name = m.name;
      const auto& f = m.pbrMetallicRoughness.baseColorFactor;
      if (f.size() == 4) out.baseColorFactor = vec4(float(f[0]), float(f[1]), float(f[2]), float(f[3]));
      out.baseColorTexture = textureInfo(m.pbrMetallicRoughness.baseColorTexture, at + "/pbrMetallicRoughness/baseColorTexture",
                                         out.baseColorUvTransform);
      // Emission: emissiveFactor (0 by default) times KHR_materials_emissive_strength.
      vec3 emissive(0.0f);
      if (m.emissiveFactor.size() == 3) {
        for (int c = 0; c < 3; ++c) {
          const double v = m.emissiveFactor[size_t(c)];
          if (!(v >= 0.0 && v <= 1.0)) fail(at + "/emissiveFactor", "components must lie in [0, 1]");
          else emissive[c] = float(v);
        }
      }
      auto strength = m.extensions.find("KHR_materials_emissive_strength");
      if (strength != m.extensions.end()) {
        const std::string where = at + "/extensions/KHR_materials_emissive_strength";
        const std::optional<double> k = extensionNumber(strength->second, "emissiveStrength", 1.0, where);
        if (k && *k < 0.0) fail(where + "/emissiveStrength", "must not be negative");
        else if (k) emissive *= float(*k);
      }
      out.emissive = emissive;
      if (emissive != vec3(0.0f))
        out.emissiveTexture = textureInfo(m.emissiveTexture, at + "/emissiveTexture", out.emissiveUvTransform);
      asset->materials.push_back(out);
    }
  }

  std::optional<uint32_t> primitive(int meshIdx, int primIdx) {
    const auto key = std::make_pair(meshIdx, primIdx);
    auto it = meshIndex.find(key);
    if (it != meshIndex.end()) return it->second;
    const tinygltf::Primitive& p = model.meshes[size_t(meshIdx)].primitives[size_t(primIdx)];
    const std::string where = "/meshes/" + std::to_string(meshIdx) + "/primitives/" + std::to_string(primIdx);
    if (p.mode != TINYGLTF_MODE_TRIANGLES && p.mode != -1) {
      meshIndex[key] = UINT32_MAX;  // points and lines are not surfaces; skipped
      return std::nullopt;
    }
    TriangleMesh mesh;
    mesh.name = model.meshes[size_t(meshIdx)].name;
    auto pos = p.attributes.find("POSITION");
    if (pos == p.attributes.end()) {
      fail(where, "primitive has no POSITION attribute");
      meshIndex[key] = UINT32_MAX;
      return std::nullopt;
    }
    std::vector<float> data;
    size_t count = 0;
    if (!readFloats(pos->second, where + "/attributes/POSITION", 3, false, data, count)) {
      meshIndex[key] = UINT32_MAX;
      return std::nullopt;
    }
    const size_t vertices = count;
    for (size_t i = 0; i < count; ++i) mesh.positions.push_back(vec3(data[3 * i], data[3 * i + 1], data[3 * i + 2]));
    auto attribute = [&](const char* name, int comps, bool normalized) -> bool {
      auto a = p.attributes.find(name);
      if (a == p.attributes.end()) return false;
      if (!readFloats(a->second, where + "/attributes/" + name, comps, normalized, data, count)) return false;
      if (count != vertices) {
        fail(where + "/attributes/" + name, "has " + std::to_string(count) + " elements, POSITION has " +
                                                std::to_string(vertices));
        return false;
      }
      return true;
    };
    if (attribute("NORMAL", 3, false))
      for (size_t i = 0; i < count; ++i) {
        vec3 n(data[3 * i], data[3 * i + 1], data[3 * i + 2]);
        const float len = glm::length(n);
        // Renormalise only what is visibly off unit length, so files round-trip bit for bit.
        if (!(len > 0.0f)) n = vec3(0, 1, 0);
        else if (std::abs(len - 1.0f) > 1e-4f) n /= len;
        mesh.normals.push_back(n);
      }
    if (attribute("TEXCOORD_0", 2, true))
      for (size_t i = 0; i < count; ++i) mesh.uvs.push_back(vec2(data[2 * i], data[2 * i + 1]));
    if (attribute("COLOR_0", 3, true) && count > 0) {
      const size_t comps = data.size() / count;  // 3 (RGB) or 4 (RGBA)
      for (size_t i = 0; i < count; ++i)
        mesh.colors.push_back(vec4(data[comps * i], data[comps * i + 1], data[comps * i + 2],
                                   comps >= 4 ? data[comps * i + 3] : 1.0f));
    }
    if (p.indices >= 0) {
      View v;
      if (!accessorView(p.indices, where + "/indices", v)) {
        meshIndex[key] = UINT32_MAX;
        return std::nullopt;
      }
      if (v.type != TINYGLTF_TYPE_SCALAR) {
        fail(where + "/indices", "indices must be scalars");
        meshIndex[key] = UINT32_MAX;
        return std::nullopt;
      }
      for (size_t i = 0; i < v.count; ++i) {
        const unsigned char* q = v.data + i * v.stride;
        uint32_t idx = 0;
        if (v.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) {
          idx = q[0];
        } else if (v.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
          uint16_t s;
          std::memcpy(&s, q, 2);
          idx = s;
        } else if (v.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
          std::memcpy(&idx, q, 4);
        } else {
          fail(where + "/indices", "indices must be unsigned byte, short or int");
          meshIndex[key] = UINT32_MAX;
          return std::nullopt;
        }
        if (idx >= vertices) {
          fail(where + "/indices", "index " + std::to_string(idx) + " at position " + std::to_string(i) +
                                       " is out of range (" + std::to_string(vertices) + " vertices)");
          meshIndex[key] = UINT32_MAX;
          return std::nullopt;
        }
        mesh.indices.push_back(idx);
      }
    } else {
      for (uint32_t i = 0; i < vertices; ++i) mesh.indices.push_back(i);
    }
    if (mesh.indices.size() % 3 != 0) {
      fail(where, "triangle list has " + std::to_string(mesh.indices.size()) + " indices, not a multiple of 3");
      meshIndex[key] = UINT32_MAX;
      return std::nullopt;
    }
    if (p.material >= 0) {
      if (size_t(p.material) >= model.materials.size())
        fail(where + "/material", "material " + std::to_string(p.material) + " does not exist");
      else
        mesh.material = p.material;
    }
    const uint32_t index = uint32_t(asset->meshes.size());
    asset->meshes.push_back(std::move(mesh));
    meshIndex[key] = index;
    return index;
  }

  mat4 localTransform(const tinygltf::Node& n) {
    if (n.matrix.size() == 16) {
      mat4 m;
      for (int i = 0; i < 16; ++i) glm::value_ptr(m)[i] = float(n.matrix[size_t(i)]);  // column-major, as GLM
      return m;
    }
    mat4 m(1.0f);
    if (n.translation.size() == 3)
      m = glm::translate(m, vec3(float(n.translation[0]), float(n.translation[1]), float(n.translation[2])));
    if (n.rotation.size() == 4)
      m = m * glm::mat4_cast(glm::normalize(
                  quat(float(n.rotation[3]), float(n.rotation[0]), float(n.rotation[1]), float(n.rotation[2]))));
    if (n.scale.size() == 3) m = glm::scale(m, vec3(float(n.scale[0]), float(n.scale[1]), float(n.scale[2])));
    return m;
  }

  // Node instances visited: shared children ("children": [1, 1] at every
  // level) multiply them, so the work is bounded, not only the depth.
  static constexpr size_t kMaxNodeInstances = 1000000;
  size_t nodeInstances = 0;

  void node(int index, const mat4& parent, int depth) {
    const std::string where = "/nodes/" + std::to_string(index);
    if (index < 0 || size_t(index) >= model.nodes.size()) {
      fail(where, "node does not exist");
      return;
    }
    if (depth > 64) {
      fail(where, "node hierarchy deeper than 64 levels (a cycle?)");
      return;
    }
    if (++nodeInstances > kMaxNodeInstances) {
      if (nodeInstances == kMaxNodeInstances + 1)
        fail(where, "more than " + std::to_string(kMaxNodeInstances) +
                        " node instances (nodes shared as children many times over)");
      return;
    }
    const tinygltf::Node& n = model.nodes[size_t(index)];
    const mat4 world = parent * localTransform(n);
    if (n.mesh >= 0) {
      if (size_t(n.mesh) >= model.meshes.size()) {
        fail(where + "/mesh", "mesh " + std::to_string(n.mesh) + " does not exist");
      } else {
        for (size_t p = 0; p < model.meshes[size_t(n.mesh)].primitives.size(); ++p)
          if (const auto m = primitive(n.mesh, int(p))) asset->instances.push_back(MeshInstance{*m, world});
      }
    }
    for (int child : n.children) node(child, world, depth + 1);
  }
};

Result<std::shared_ptr<MeshAsset>> convert(const tinygltf::Model& model, const std::string& file) {
  auto asset = std::make_shared<MeshAsset>();
  asset->name = std::filesystem::path(file).filename().string();
  asset->source = file;
  Loader loader{model, file, {}, asset.get(), {}, {}};
  loader.materials();
  std::vector<int> roots;
  if (!model.scenes.empty()) {
    const int s = model.defaultScene >= 0 && size_t(model.defaultScene) < model.scenes.size() ? model.defaultScene : 0;
    roots = model.scenes[size_t(s)].nodes;
  } else {
    // No scene: every node that is nobody's child is a root.
    std::vector<bool> isChild(model.nodes.size(), false);
    for (const auto& n : model.nodes)
      for (int c : n.children)
        if (c >= 0 && size_t(c) < isChild.size()) isChild[size_t(c)] = true;
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (!isChild[i]) roots.push_back(int(i));
  }
  for (int r : roots)
    if (loader.nodeInstances <= Loader::kMaxNodeInstances) loader.node(r, mat4(1.0f), 0);
  if (!loader.errors.empty()) return loader.errors;
  if (asset->instances.empty()) return Error(file, "", "contains no triangle meshes");
  return asset;
}

bool isGlb(const std::string& bytes) { return bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0; }

// The deepest nesting of arrays and objects in JSON text (strings skipped):
// tinygltf's parser recurses per level and overflows the stack on deep input.
size_t jsonNesting(const char* text, size_t size) {
  size_t depth = 0, deepest = 0;
  bool inString = false;
  for (size_t i = 0; i < size; ++i) {
    const char c = text[i];
    if (inString) {
      if (c == '\\') ++i;
      else if (c == '"') inString = false;
    } else if (c == '"') {
      inString = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return deepest;
}

// Extensions whose absence changes what a model looks like: a model that
// requires one nimbus does not implement is refused, naming it.
const std::set<std::string>& supportedExtensions() {
  static const std::set<std::string> s = {"KHR_texture_transform", "KHR_materials_emissive_strength"};
  return s;
}

// Buffers and images named by URI: read only from the model's folder or below.
struct FileAccess {
  std::filesystem::path folder;
  std::string referrer;
};

bool readInsideFolder(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
  const FileAccess& access = *static_cast<const FileAccess*>(user);
  const Status inside = checkInsideFolder(access.folder, path, access.referrer);
  Status ok = inside ? checkInputFile(path) : inside;
  if (!ok) {
    if (err) *err += ok.error().diagnostics().front().message + "\n";
    return false;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (err) *err += path + ": cannot open for reading\n";
    return false;
  }
  out->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return true;
}

Result<std::shared_ptr<MeshAsset>> loadBytes(const std::string& bytes, const std::string& name,
                                             const std::filesystem::path& baseDir) {
  // The JSON of a .gltf, or the JSON chunk of a .glb (its length at byte 12).
  size_t jsonStart = 0, jsonSize = bytes.size();
  if (isGlb(bytes) && bytes.size() >= 20) {
    uint32_t chunk = 0;
    std::memcpy(&chunk, bytes.data() + 12, 4);
    jsonStart = 20;
    jsonSize = std::min<size_t>(chunk, bytes.size() - 20);
  }
  constexpr size_t kMaxNesting = 256;
  if (jsonNesting(bytes.data() + jsonStart, jsonSize) > kMaxNesting)
    return Error(name, "", "JSON nested more than " + std::to_string(kMaxNesting) + " levels deep");
  // Files the model names (buffers, images): beside it or below, by
  // relative URI; data: URIs are inline. Checked here, where the URI is
  // still as written (tinygltf joins it to the folder).
  {
    const nlohmann::json doc = nlohmann::json::parse(bytes.begin() + long(jsonStart),
                                                     bytes.begin() + long(jsonStart + jsonSize), nullptr, false);
    if (doc.is_object())
      for (const char* list : {"buffers", "images"}) {
        const auto it = doc.find(list);
        if (it == doc.end() || !it->is_array()) continue;
        for (size_t i = 0; i < it->size(); ++i) {
          const nlohmann::json& item = (*it)[i];
          if (!item.is_object() || !item.contains("uri") || !item["uri"].is_string()) continue;
          const std::string uri = item["uri"].get<std::string>();
          if (uri.rfind("data:", 0) == 0) continue;
          const std::string where = std::string("/") + list + "/" + std::to_string(i) + "/uri";
          if (uri.find("://") != std::string::npos)
            return Error(name, where, "'" + uri + "': only relative file names and data: URIs are read");
          Result<std::filesystem::path> file = resolveInside(baseDir, uri, name);
          if (!file) return Error(name, where, file.error().diagnostics().front().message);
        }
      }
  }
  tinygltf::TinyGLTF gltf;
  FileAccess access{baseDir, name};
  gltf.SetFsCallbacks(tinygltf::FsCallbacks{
      [](const std::string&, void*) { return true; },  // reading says why a file cannot be read
      [](const std::string& path, void*) { return path; },  // no expansion of ~ or variables
      readInsideFolder,
      [](std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
        if (err) *err += "writing is not allowed while loading";
        return false;
      },
      &access});
  tinygltf::Model model;
  std::string err, warn;
  bool ok;
  if (isGlb(bytes)) {
    ok = gltf.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                   unsigned(bytes.size()), baseDir.string());
  } else {
    ok = gltf.LoadASCIIFromString(&model, &err, &warn, bytes.data(), unsigned(bytes.size()), baseDir.string());
  }
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
    return Error(name, "", "not a valid glTF file: " + (err.empty() ? std::string("unknown error") : err));
  }
  for (const std::string& e : model.extensionsRequired)
    if (!supportedExtensions().count(e))
      return Error(name, "/extensionsRequired", "requires the extension " + e + ", which nimbus does not implement");
  for (const std::string& e : model.extensionsUsed)
    if (!supportedExtensions().count(e) &&
        std::find(model.extensionsRequired.begin(), model.extensionsRequired.end(), e) == model.extensionsRequired.end())
      logWarning(name + ": uses the extension " + e + ", which nimbus ignores (the model may look different)");
  return convert(model, name);
}

}  // namespace

Result<std::shared_ptr<MeshAsset>> loadGltf(const std::filesystem::path& file) {
  if (Status ok = checkInputFile(file); !ok) return ok.error();
  std::ifstream in(file, std::ios::binary);
  if (!in) return Error(file.string(), "", "cannot open for reading");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return loadBytes(bytes, file.string(), file.parent_path());
}

Result<std::shared_ptr<MeshAsset>> loadGltfFromMemory(const std::string& bytes, const std::string& name,
                                                      const std::filesystem::path& baseDir) {
  return loadBytes(bytes, name, baseDir);
}

Status writeGltf(const MeshAsset& asset, const std::filesystem::path& file) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "nimbus";
  tinygltf::Buffer buffer;
  auto append = [&](const void* data, size_t bytes) {
    while (buffer.data.size() % 4) buffer.data.push_back(0);
    const size_t offset = buffer.data.size();
    const auto* p = static_cast<const unsigned char*>(data);
    buffer.data.insert(buffer.data.end(), p, p + bytes);
    return offset;
  };
  auto addAccessor = [&](const void* data, size_t count, int type, int componentType, size_t elementSize,
                         int target) {
    tinygltf::BufferView bv;
    bv.buffer = 0;
    bv.byteOffset = append(data, count * elementSize);
    bv.byteLength = count * elementSize;
    bv.target = target;
    model.bufferViews.push_back(bv);
    tinygltf::Accessor a;
    a.bufferView = int(model.bufferViews.size() - 1);
    a.count = count;
    a.type = type;
    a.componentType = componentType;
    model.accessors.push_back(a);
    return int(model.accessors.size() - 1);
  };

  std::map<const Texture*, int> textureIndex;
  for (const Material& m : asset.materials) {
    tinygltf::Material out;
    out.name = m.name;
    out.pbrMetallicRoughness.baseColorFactor = {m.baseColorFactor.r, m.baseColorFactor.g, m.baseColorFactor.b,
                                                m.baseColorFactor.a};
    out.pbrMetallicRoughness.metallicFactor = 0.0;
    if (m.baseColorTexture) {
      auto it = textureIndex.find(m.baseColorTexture.get());
      if (it == textureIndex.end()) {
        tinygltf::Image img;
        img.width = m.baseColorTexture->width;
        img.height = m.baseColorTexture->height;
        img.component = 4;
        img.bits = 8;
        img.pixel_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
        img.mimeType = "image/png";
        img.image = m.baseColorTexture->rgba;
        model.images.push_back(img);
        tinygltf::Texture tex;
        tex.source = int(model.images.size() - 1);
        model.textures.push_back(tex);
        it = textureIndex.emplace(m.baseColorTexture.get(), int(model.textures.size() - 1)).first;
      }
      out.pbrMetallicRoughness.baseColorTexture.index = it->second;
    }
    model.materials.push_back(out);
  }

  for (const TriangleMesh& mesh : asset.meshes) {
    tinygltf::Mesh out;
    out.name = mesh.name;
    tinygltf::Primitive p;
    p.mode = TINYGLTF_MODE_TRIANGLES;
    p.material = mesh.material;
    const int pos = addAccessor(mesh.positions.data(), mesh.positions.size(), TINYGLTF_TYPE_VEC3,
                                TINYGLTF_COMPONENT_TYPE_FLOAT, 12, TINYGLTF_TARGET_ARRAY_BUFFER);
    const Aabb b = mesh.bounds();
    model.accessors[size_t(pos)].minValues = {b.min.x, b.min.y, b.min.z};
    model.accessors[size_t(pos)].maxValues = {b.max.x, b.max.y, b.max.z};
    p.attributes["POSITION"] = pos;
    if (!mesh.normals.empty())
      p.attributes["NORMAL"] = addAccessor(mesh.normals.data(), mesh.normals.size(), TINYGLTF_TYPE_VEC3,
                                           TINYGLTF_COMPONENT_TYPE_FLOAT, 12, TINYGLTF_TARGET_ARRAY_BUFFER);
    if (!mesh.uvs.empty())
      p.attributes["TEXCOORD_0"] = addAccessor(mesh.uvs.data(), mesh.uvs.size(), TINYGLTF_TYPE_VEC2,
                                               TINYGLTF_COMPONENT_TYPE_FLOAT, 8, TINYGLTF_TARGET_ARRAY_BUFFER);
    if (!mesh.colors.empty())
      p.attributes["COLOR_0"] = addAccessor(mesh.colors.data(), mesh.colors.size(), TINYGLTF_TYPE_VEC4,
                                            TINYGLTF_COMPONENT_TYPE_FLOAT, 16, TINYGLTF_TARGET_ARRAY_BUFFER);
    p.indices = addAccessor(mesh.indices.data(), mesh.indices.size(), TINYGLTF_TYPE_SCALAR,
                            TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    out.primitives.push_back(p);
    model.meshes.push_back(out);
  }
  model.buffers.push_back(buffer);

  tinygltf::Scene scene;
  for (const MeshInstance& inst : asset.instances) {
    tinygltf::Node n;
    n.mesh = int(inst.mesh);
    const float* m = glm::value_ptr(inst.transform);
    if (inst.transform != mat4(1.0f)) n.matrix.assign(m, m + 16);
    model.nodes.push_back(n);
    scene.nodes.push_back(int(model.nodes.size() - 1));
  }
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  const std::string ext = file.extension().string();
  const bool binary = ext == ".glb" || ext == ".GLB";
  tinygltf::TinyGLTF gltf;
  if (!gltf.WriteGltfSceneToFile(&model, file.string(), /*embedImages=*/true, /*embedBuffers=*/true,
                                 /*prettyPrint=*/!binary, binary))
    return Error(file.string(), "", "could not write glTF file");
  return Ok{};
}

}  // namespace nimbus
