#include "nimbus/engine/mesh.h"

#include <array>

namespace nimbus {

namespace {
const std::array<float, 256>& srgbToLinearTable() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) {
      const float c = float(i) / 255.0f;
      t[size_t(i)] = c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
    }
    return t;
  }();
  return table;
}

int wrap(int i, int n) {
  const int m = i % n;
  return m < 0 ? m + n : m;
}
}  // namespace

vec4 Texture::sample(vec2 uv) const {
  if (width <= 0 || height <= 0) return vec4(1.0f);
  const auto& lut = srgbToLinearTable();
  // Far-out coordinates (a file's, or a texture transform's) are wrapped
  // first so that the texel index fits an int; non-finite ones take texel 0.
  for (int a = 0; a < 2; ++a) {
    if (!std::isfinite(uv[a])) uv[a] = 0.0f;
    else if (std::abs(uv[a]) > 1e6f) uv[a] -= std::floor(uv[a]);
  }
  // Texel centres at (i + 0.5) / width.
  const float fx = uv.x * float(width) - 0.5f;
  const float fy = uv.y * float(height) - 0.5f;
  const float x0f = std::floor(fx), y0f = std::floor(fy);
  const float ax = fx - x0f, ay = fy - y0f;
  const int x0 = wrap(int(x0f), width), x1 = wrap(int(x0f) + 1, width);
  const int y0 = wrap(int(y0f), height), y1 = wrap(int(y0f) + 1, height);
  auto texel = [&](int x, int y) {
    const uint8_t* p = &rgba[(size_t(y) * size_t(width) + size_t(x)) * 4];
    return vec4(lut[p[0]], lut[p[1]], lut[p[2]], float(p[3]) / 255.0f);
  };
  const vec4 top = glm::mix(texel(x0, y0), texel(x1, y0), ax);
  const vec4 bottom = glm::mix(texel(x0, y1), texel(x1, y1), ax);
  return glm::mix(top, bottom, ay);
}

glm::mat3 textureTransform(vec2 offset, float rotation, vec2 scale) {
  const float c = std::cos(rotation), s = std::sin(rotation);
  // Columns (glm is column-major): T * R * S.
  const glm::mat3 T(1, 0, 0, 0, 1, 0, offset.x, offset.y, 1);
  const glm::mat3 R(c, -s, 0, s, c, 0, 0, 0, 1);
  const glm::mat3 S(scale.x, 0, 0, 0, scale.y, 0, 0, 0, 1);
  return T * R * S;
}

Aabb TriangleMesh::bounds() const {
  Aabb b;
  for (const vec3& p : positions) b.extend(p);
  return b;
}

size_t MeshAsset::triangleCount() const {
  size_t n = 0;
  for (const MeshInstance& inst : instances) n += meshes[inst.mesh].triangleCount();
  return n;
}

Aabb MeshAsset::bounds() const {
  Aabb b;
  for (const MeshInstance& inst : instances) b.extend(transformAabb(inst.transform, meshes[inst.mesh].bounds()));
  return b;
}

const Material& defaultMaterial() {
  static const Material m{"default", vec4(0.8f, 0.8f, 0.8f, 1.0f), nullptr};
  return m;
}

bool meshContainsPoint(const MeshAsset& asset, const mat4& assetToWorld, const vec3& p) {
  // The upward ray from p crosses a triangle when p's (x, z) lies inside the
  // triangle's (x, z) projection and the triangle is above p there. Edges
  // shared by two triangles are owned by one of them (half-open rule on the
  // edge functions' signs), so a ray through an edge counts once.
  auto edge = [](const vec2& a, const vec2& b, const vec2& q) {
    return double(b.x - a.x) * double(q.y - a.y) - double(b.y - a.y) * double(q.x - a.x);
  };
  auto owns = [](double e, const vec2& a, const vec2& b) {
    if (e != 0.0) return e > 0.0;
    return b.y > a.y || (b.y == a.y && b.x < a.x);  // top-left style tie break
  };
  const vec2 q(p.x, p.z);
  int crossings = 0;
  for (const MeshInstance& inst : asset.instances) {
    const TriangleMesh& m = asset.meshes[inst.mesh];
    const mat4 toWorld = assetToWorld * inst.transform;
    const Aabb box = transformAabb(toWorld, m.bounds());
    if (box.empty() || p.x < box.min.x || p.x > box.max.x || p.z < box.min.z || p.z > box.max.z || p.y > box.max.y)
      continue;
    for (size_t t = 0; t + 2 < m.indices.size(); t += 3) {
      vec3 w[3];
      for (int k = 0; k < 3; ++k) w[k] = vec3(toWorld * vec4(m.positions[m.indices[t + size_t(k)]], 1.0f));
      vec2 a(w[0].x, w[0].z), b(w[1].x, w[1].z), c(w[2].x, w[2].z);
      double area = edge(a, b, c);
      if (area == 0.0) continue;  // vertical or degenerate: the ray grazes it
      if (area < 0.0) {
        std::swap(b, c);
        std::swap(w[1], w[2]);
        area = -area;
      }
      const double e0 = edge(b, c, q), e1 = edge(c, a, q), e2 = edge(a, b, q);
      if (!owns(e0, b, c) || !owns(e1, c, a) || !owns(e2, a, b)) continue;
      const double y = (e0 * w[0].y + e1 * w[1].y + e2 * w[2].y) / area;
      if (y > double(p.y)) ++crossings;
    }
  }
  return (crossings & 1) != 0;
}

}  // namespace nimbus
