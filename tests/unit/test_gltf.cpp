// glTF loading of real files written by other tools, a round trip of a
// generated file through tinygltf, and malformed files as errors.
#include <gtest/gtest.h>

#include <fstream>

#include "nimbus/engine/gltf.h"
#include "nimbus/engine/primitives.h"
#include "test_support.h"

namespace nimbus {
namespace {

std::string readAll(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(Gltf, LoadsCesiumBox) {
  auto box = loadGltf(test::assetPath("Box.gltf"));
  ASSERT_TRUE(box.ok()) << box.error().format();
  EXPECT_EQ((*box)->triangleCount(), 12u);
  ASSERT_EQ((*box)->materials.size(), 1u);
  EXPECT_NEAR((*box)->materials[0].baseColorFactor.r, 0.8f, 1e-6f);
  // The root node rotates the Z-up model to Y-up: the unit cube stays a unit cube.
  const Aabb b = (*box)->bounds();
  EXPECT_NEAR(b.extent().x, 1.0f, 1e-5f);
  EXPECT_NEAR(b.extent().y, 1.0f, 1e-5f);
  EXPECT_NEAR(b.extent().z, 1.0f, 1e-5f);
}

TEST(Gltf, LoadsEmbeddedTexture) {
  auto box = loadGltf(test::assetPath("BoxTextured.gltf"));
  ASSERT_TRUE(box.ok()) << box.error().format();
  const auto& tex = (*box)->materials.at(0).baseColorTexture;
  ASSERT_TRUE(tex);
  EXPECT_EQ(tex->width, 211);
  EXPECT_EQ(tex->height, 211);
  EXPECT_FALSE((*box)->meshes[0].uvs.empty());
  // The Cesium logo is not a flat colour.
  const vec4 a = tex->sample(vec2(0.1f, 0.1f)), c = tex->sample(vec2(0.5f, 0.5f));
  EXPECT_GT(glm::length(vec3(a) - vec3(c)), 0.05f);
}

TEST(Gltf, FlattensNodeHierarchy) {
  auto box = loadGltf(test::assetPath("BoxAnimated.gltf"));
  ASSERT_TRUE(box.ok()) << box.error().format();
  EXPECT_EQ((*box)->meshes.size(), 2u);
  ASSERT_EQ((*box)->instances.size(), 2u);
  // Scene roots are nodes 3 (mesh 1) and 0 (-> 1 -> 2, mesh 0, three levels deep); the
  // rotations are -identity quaternions, so both instances end up untransformed.
  EXPECT_NE((*box)->instances[0].mesh, (*box)->instances[1].mesh);
  const mat4 m = (*box)->instances[1].transform;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(m[c][r], c == r ? 1.0f : 0.0f, 1e-6f);
}

TEST(Gltf, GeneratedFileRoundTrips) {
  auto sphere = makeSphereMesh(vec4(0.2f, 0.4f, 0.6f, 1.0f), 16);
  sphere->materials[0].baseColorTexture = makeCheckerTexture(vec3(1, 0, 0), vec3(0, 0, 1), 2, 4);
  sphere->meshes[0].colors.assign(sphere->meshes[0].positions.size(), vec4(0.5f, 1.0f, 0.25f, 1.0f));
  sphere->instances[0].transform = glm::mat4_cast(glm::angleAxis(0.3f, vec3(0, 1, 0)));
  const auto dir = test::outputDir("gltf_roundtrip");
  for (const char* name : {"sphere.gltf", "sphere.glb"}) {
    ASSERT_TRUE(writeGltf(*sphere, dir / name).ok());
    auto back = loadGltf(dir / name);
    ASSERT_TRUE(back.ok()) << back.error().format();
    const TriangleMesh& a = sphere->meshes[0];
    const TriangleMesh& b = (*back)->meshes.at(0);
    EXPECT_EQ(a.positions, b.positions);
    EXPECT_EQ(a.normals, b.normals);
    EXPECT_EQ(a.uvs, b.uvs);
    EXPECT_EQ(a.colors, b.colors);
    EXPECT_EQ(a.indices, b.indices);
    EXPECT_EQ((*back)->instances[0].transform, sphere->instances[0].transform);
    EXPECT_EQ((*back)->materials[0].baseColorFactor, sphere->materials[0].baseColorFactor);
    ASSERT_TRUE((*back)->materials[0].baseColorTexture);
    EXPECT_EQ((*back)->materials[0].baseColorTexture->rgba, sphere->materials[0].baseColorTexture->rgba);
  }
}

TEST(Gltf, MalformedFilesAreErrors) {
  const std::string box = readAll(test::assetPath("Box.gltf"));
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = box;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  struct Case {
    std::string bytes;
    const char* fragment;
  };
  const Case cases[] = {
      {box.substr(0, box.size() / 2), "not a valid glTF file"},
      {"", "not a valid glTF file"},
      {"glTF\x02\x00\x00\x00garbage", "not a valid glTF file"},
      {std::string("\x89PNG\r\n\x1a\n", 8), "not a valid glTF file"},
      {replace("\"indices\": 0", "\"indices\": 7"), "accessor out of bounds"},
      {replace("\"count\": 36", "\"count\": 3600"), "reads past the end of its bufferView"},
      {replace("\"mesh\": 0", "\"mesh\": 4"), "/nodes/1/mesh: mesh 4 does not exist"},
      {replace("\"POSITION\": 2", "\"COLOR_9\": 2"), "primitive has no POSITION attribute"},
      {R"({"asset": {"version": "2.0"}, "scenes": [{"nodes": []}]})", "contains no triangle meshes"},
  };
  for (const Case& c : cases) {
    auto r = loadGltfFromMemory(c.bytes, "model.gltf");
    ASSERT_FALSE(r.ok()) << c.fragment;
    EXPECT_NE(r.error().format().find(c.fragment), std::string::npos)
        << "expected '" << c.fragment << "' in: " << r.error().format();
    EXPECT_EQ(r.error().format().rfind("model.gltf", 0), 0u) << r.error().format();
  }
  auto missing = loadGltf("/no/such/model.glb");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().format().find("no such file"), std::string::npos);
}

// KHR_texture_transform and KHR_materials_emissive_strength, required by a
// file, are implemented; the transform follows the extension's example (the
// lower-left quadrant, rotated clockwise 90 degrees).
TEST(Gltf, TextureTransformAndEmissiveStrength) {
  const std::string box = readAll(test::assetPath("BoxTextured.gltf"));
  auto patched = [&](const std::string& material, const std::string& extensions) {
    std::string s = box;
    const std::string from = R"("baseColorTexture": {
                    "index": 0
                }
            }
        }
    ],)";
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos);
    s.replace(at, from.size(), material);
    return s.replace(s.find('{') + 1, 0, extensions);
  };
  const std::string quadrant = patched(R"("baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform":
      {"offset": [0, 1], "rotation": 1.57079632679, "scale": [0.5, 0.5]}}}},
      "emissiveFactor": [1, 0.5, 0.25], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}}],)",
                                       R"("extensionsRequired": ["KHR_texture_transform", "KHR_materials_emissive_strength"],
      "extensionsUsed": ["KHR_texture_transform", "KHR_materials_emissive_strength"],)");
  auto r = loadGltfFromMemory(quadrant, "quadrant.gltf");
  ASSERT_TRUE(r.ok()) << r.error().format();
  const Material& m = (*r)->materials.at(0);
  auto uv = [&](float u, float v) { return vec2(m.baseColorUvTransform * vec3(u, v, 1.0f)); };
  // The unit square maps onto u in [0, 0.5], v in [0.5, 1]: the lower-left
  // quadrant (v = 1 is the image's bottom row), turned so that the image
  // appears rotated clockwise.
  const vec2 corners[4] = {uv(0, 0), uv(1, 0), uv(1, 1), uv(0, 1)};
  const vec2 expected[4] = {vec2(0.0f, 1.0f), vec2(0.0f, 0.5f), vec2(0.5f, 0.5f), vec2(0.5f, 1.0f)};
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(corners[k].x, expected[k].x, 1e-6f) << k;
    EXPECT_NEAR(corners[k].y, expected[k].y, 1e-6f) << k;
  }
  EXPECT_EQ(m.emissive, vec3(4.0f, 2.0f, 1.0f));
  // Without the extension the transform is the identity and nothing emits.
  auto plain = loadGltfFromMemory(box, "plain.gltf");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ((*plain)->materials.at(0).baseColorUvTransform, glm::mat3(1.0f));
  EXPECT_EQ((*plain)->materials.at(0).emissive, vec3(0.0f));
  // Bad values are errors at their place.
  auto bad = loadGltfFromMemory(patched(R"("baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform":
      {"scale": [1, "x"]}}}}}],)", ""), "bad.gltf");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().format().find("/materials/0/pbrMetallicRoughness/baseColorTexture/extensions/KHR_texture_transform/scale"),
            std::string::npos) << bad.error().format();
  auto uv1 = loadGltfFromMemory(patched(R"("baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform":
      {"texCoord": 1}}}}}],)", ""), "uv1.gltf");
  ASSERT_FALSE(uv1.ok());
  EXPECT_NE(uv1.error().format().find("TEXCOORD_1"), std::string::npos) << uv1.error().format();
  // Other required extensions are still refused by name.
  auto draco = loadGltfFromMemory(patched(R"("baseColorTexture": {"index": 0}}}],)",
                                          R"("extensionsRequired": ["KHR_draco_mesh_compression"],)"), "draco.gltf");
  ASSERT_FALSE(draco.ok());
  EXPECT_NE(draco.error().format().find("KHR_draco_mesh_compression"), std::string::npos);
}

TEST(Gltf, OutOfRangeIndexIsAnError) {
  // A hand-made file: 3 vertices, an index of 5.
  auto tri = std::make_shared<MeshAsset>();
  TriangleMesh m;
  m.positions = {vec3(0), vec3(1, 0, 0), vec3(0, 1, 0)};
  m.indices = {0, 1, 2};
  tri->meshes.push_back(m);
  tri->instances.push_back({0, mat4(1.0f)});
  const auto dir = test::outputDir("gltf_bad_index");
  ASSERT_TRUE(writeGltf(*tri, dir / "tri.gltf").ok());
  auto good = loadGltf(dir / "tri.gltf");
  ASSERT_TRUE(good.ok()) << good.error().format();
  tri->meshes[0].indices = {0, 1, 5};
  ASSERT_TRUE(writeGltf(*tri, dir / "bad.gltf").ok());
  auto bad = loadGltf(dir / "bad.gltf");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().format().find("index 5 at position 2 is out of range (3 vertices)"), std::string::npos)
      << bad.error().format();
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

TEST(Gltf, ExternalBufferAndImageFiles) {
  const auto dir = test::outputDir("gltf_external");
  // tri.bin: three float3 positions, three float2 uvs, three uint16 indices.
  const float positions[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const float uvs[6] = {0, 0, 1, 0, 0, 1};
  const uint16_t indices[3] = {0, 1, 2};
  {
    std::ofstream bin(dir / "tri.bin", std::ios::binary);
    bin.write(reinterpret_cast<const char*>(positions), sizeof positions);
    bin.write(reinterpret_cast<const char*>(uvs), sizeof uvs);
    bin.write(reinterpret_cast<const char*>(indices), sizeof indices);
  }
  Rgb8Image img{2, 2, {255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255}};
  ASSERT_TRUE(writeRgb8(dir / "tex.png", img).ok());
  test::writeFile(dir / "tri.gltf", R"({
    "asset": {"version": "2.0"},
    "buffers": [{"uri": "tri.bin", "byteLength": 66}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                    {"buffer": 0, "byteOffset": 36, "byteLength": 24},
                    {"buffer": 0, "byteOffset": 60, "byteLength": 6}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
                  {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
                  {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"}],
    "images": [{"uri": "tex.png"}],
    "textures": [{"source": 0}],
    "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "baseColorFactor": [1, 1, 1, 1]}}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
    "nodes": [{"mesh": 0, "translation": [0, 0, -2]}],
    "scenes": [{"nodes": [0]}], "scene": 0})");
  auto tri = loadGltf(dir / "tri.gltf");
  ASSERT_TRUE(tri.ok()) << tri.error().format();
  EXPECT_EQ((*tri)->triangleCount(), 1u);
  EXPECT_EQ((*tri)->meshes[0].positions[1], vec3(1, 0, 0));
  EXPECT_EQ((*tri)->meshes[0].uvs[2], vec2(0, 1));
  EXPECT_EQ((*tri)->instances[0].transform[3], vec4(0, 0, -2, 1));
  ASSERT_TRUE((*tri)->materials[0].baseColorTexture);
  EXPECT_EQ((*tri)->materials[0].baseColorTexture->width, 2);
  EXPECT_EQ((*tri)->materials[0].baseColorTexture->rgba[0], 255);  // red top-left texel

  // The same file without its buffer is an error, not a crash.
  std::filesystem::remove(dir / "tri.bin");
  auto missing = loadGltf(dir / "tri.gltf");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().format().find("tri.gltf"), std::string::npos);
}

}  // namespace
}  // namespace nimbus
