#include "nimbus/content/procedural_ground.h"

#include "nimbus/content/noise.h"

namespace nimbus {

float groundHeight(const GroundParams& p, float x, float z) {
  const float s = 1.0f / p.featureMetres;
  // A broad valley through the middle plus fBm hills.
  const float valley = -0.6f * std::exp(-std::pow((x - p.center.x) * s * 1.6f, 2.0f));
  const float hills = fbm2((x - p.center.x) * s, (z - p.center.z) * s, p.seed, 5);
  return p.heightMetres * (hills + valley + 0.3f);
}

std::shared_ptr<MeshAsset> makeGroundMesh(const GroundParams& p) {
  TriangleMesh m;
  m.name = "ground";
  const int n = std::max(p.cells, 1);
  const float step = p.sizeMetres / float(n);
  const float origin = -0.5f * p.sizeMetres;
  auto height = [&](int i, int j) {
    const float x = p.center.x + origin + float(i) * step, z = p.center.z + origin + float(j) * step;
    return groundHeight(p, x, z);
  };
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const float x = p.center.x + origin + float(i) * step, z = p.center.z + origin + float(j) * step;
      const float h = height(i, j);
      m.positions.push_back(vec3(x, p.center.y + h, z));
      // Central differences (one-sided at the border) for the normal.
      const float hx = height(std::min(i + 1, n), j) - height(std::max(i - 1, 0), j);
      const float hz = height(i, std::min(j + 1, n)) - height(i, std::max(j - 1, 0));
      const float dx = float(std::min(i + 1, n) - std::max(i - 1, 0)) * step;
      const float dz = float(std::min(j + 1, n) - std::max(j - 1, 0)) * step;
      const vec3 normal = glm::normalize(vec3(-hx / dx, 1.0f, -hz / dz));
      m.normals.push_back(normal);
      // Grass on gentle slopes, earth in the valley floor, rock on steep parts.
      const float slope = 1.0f - normal.y;
      const vec3 grass(0.20f, 0.32f, 0.10f), earth(0.32f, 0.26f, 0.18f), rock(0.38f, 0.36f, 0.34f);
      vec3 c = glm::mix(earth, grass, glm::smoothstep(-0.3f * p.heightMetres, 0.2f * p.heightMetres, h));
      c = glm::mix(c, rock, glm::smoothstep(0.04f, 0.12f, slope));
      m.colors.push_back(vec4(c, 1.0f));
    }
  }
  const uint32_t stride = uint32_t(n + 1);
  for (uint32_t j = 0; j < uint32_t(n); ++j) {
    for (uint32_t i = 0; i < uint32_t(n); ++i) {
      const uint32_t a = j * stride + i, b = a + stride;
      m.indices.insert(m.indices.end(), {a, b, a + 1, a + 1, b, b + 1});
    }
  }
  m.material = 0;
  auto asset = std::make_shared<MeshAsset>();
  asset->materials.push_back(Material{"ground", vec4(1.0f), nullptr});  // colour from the vertices
  asset->name = "ground";
  asset->source = "procedural:ground";
  asset->meshes.push_back(std::move(m));
  asset->instances.push_back(MeshInstance{0, mat4(1.0f)});
  return asset;
}

}  // namespace nimbus
