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

}  // namespace nimbus
