#include "nimbus/engine/primitives.h"

namespace nimbus {

namespace {
std::shared_ptr<MeshAsset> wrap(TriangleMesh mesh, const vec4& color, const std::string& kind) {
  auto asset = std::make_shared<MeshAsset>();
  asset->name = kind;
  asset->source = "primitive:" + kind;
  mesh.name = kind;
  mesh.material = 0;
  asset->meshes.push_back(std::move(mesh));
  asset->materials.push_back(Material{kind, color, nullptr});
  asset->instances.push_back(MeshInstance{0, mat4(1.0f)});
  return asset;
}

uint8_t toSrgb8(float linear) {
  const float c = std::clamp(linear, 0.0f, 1.0f);
  const float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
  return uint8_t(std::lround(s * 255.0f));
}
}  // namespace

std::shared_ptr<MeshAsset> makeBoxMesh(const vec4& color) {
  TriangleMesh m;
  const vec3 normals[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (const vec3& n : normals) {
    // Two tangents with u x v = n so the winding faces outward.
    const vec3 u = std::abs(n.y) > 0.5f ? vec3(1, 0, 0) : glm::normalize(glm::cross(vec3(0, 1, 0), n));
    const vec3 v = glm::cross(n, u);
    const uint32_t base = uint32_t(m.positions.size());
    const vec2 corners[4] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    for (const vec2& c : corners) {
      m.positions.push_back(0.5f * (n + c.x * u + c.y * v));
      m.normals.push_back(n);
      m.uvs.push_back(vec2(0.5f * (c.x + 1.0f), 0.5f * (1.0f - c.y)));
    }
    for (uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u}) m.indices.push_back(base + i);
  }
  return wrap(std::move(m), color, "box");
}

std::shared_ptr<MeshAsset> makeSphereMesh(const vec4& color, int segments) {
  segments = std::max(segments, 3);
  const int rings = std::max(segments / 2, 2);
  TriangleMesh m;
  for (int r = 0; r <= rings; ++r) {
    const float theta = kPi * float(r) / float(rings);
    for (int s = 0; s <= segments; ++s) {
      const float phi = 2.0f * kPi * float(s) / float(segments);
      const vec3 n(std::sin(theta) * std::cos(phi), std::cos(theta), -std::sin(theta) * std::sin(phi));
      m.positions.push_back(0.5f * n);
      m.normals.push_back(n);
      m.uvs.push_back(vec2(float(s) / float(segments), float(r) / float(rings)));
    }
  }
  const uint32_t stride = uint32_t(segments + 1);
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const uint32_t a = uint32_t(r) * stride + uint32_t(s), b = a + stride;
      if (r != 0) m.indices.insert(m.indices.end(), {a, b, a + 1});
      if (r != rings - 1) m.indices.insert(m.indices.end(), {a + 1, b, b + 1});
    }
  }
  return wrap(std::move(m), color, "sphere");
}

std::shared_ptr<MeshAsset> makePlaneMesh(const vec4& color, int subdivisions) {
  subdivisions = std::max(subdivisions, 1);
  TriangleMesh m;
  const uint32_t n = uint32_t(subdivisions);
  for (uint32_t j = 0; j <= n; ++j) {
    for (uint32_t i = 0; i <= n; ++i) {
      const float u = float(i) / float(n), v = float(j) / float(n);
      m.positions.push_back(vec3(u - 0.5f, 0.0f, v - 0.5f));
      m.normals.push_back(vec3(0, 1, 0));
      m.uvs.push_back(vec2(u, v));
    }
  }
  for (uint32_t j = 0; j < n; ++j) {
    for (uint32_t i = 0; i < n; ++i) {
      const uint32_t a = j * (n + 1) + i, b = a + n + 1;
      // Counter-clockwise seen from +Y.
      m.indices.insert(m.indices.end(), {a, b, a + 1, a + 1, b, b + 1});
    }
  }
  return wrap(std::move(m), color, "plane");
}

std::shared_ptr<Texture> makeCheckerTexture(const vec3& colorA, const vec3& colorB, int cells, int pixelsPerCell) {
  auto t = std::make_shared<Texture>();
  cells = std::max(cells, 1);
  pixelsPerCell = std::max(pixelsPerCell, 1);
  t->width = t->height = cells * pixelsPerCell;
  t->rgba.resize(size_t(t->width) * size_t(t->height) * 4);
  for (int y = 0; y < t->height; ++y) {
    for (int x = 0; x < t->width; ++x) {
      const bool odd = ((x / pixelsPerCell) + (y / pixelsPerCell)) % 2 == 1;
      const vec3& c = odd ? colorB : colorA;
      uint8_t* p = &t->rgba[(size_t(y) * size_t(t->width) + size_t(x)) * 4];
      p[0] = toSrgb8(c.r);
      p[1] = toSrgb8(c.g);
      p[2] = toSrgb8(c.b);
      p[3] = 255;
    }
  }
  return t;
}

}  // namespace nimbus
