#include "nimbus/content/clouds.h"

#include <algorithm>
#include <cmath>

#include "nimbus/content/noise.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

float smoothstep(float a, float b, float x) {
  const float t = std::clamp((x - a) / (b - a), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

}  // namespace

Result<std::shared_ptr<CloudField>> makeCumulusField(const ProceduralCloudParams& p) {
  char name[160];
  std::snprintf(name, sizeof name, "procedural cumulus %dx%dx%d seed %u coverage %.2f", p.dims.x, p.dims.y, p.dims.z,
                p.seed, double(p.coverage));
  Result<std::shared_ptr<CloudField>> created = CloudField::create(p.dims, p.cellSize, name);
  if (!created) return created;
  std::shared_ptr<CloudField> field = *created;
  const glm::ivec3 n = p.dims;
  // Length scales follow the layer's thickness H: cumulus cells about as
  // wide as they are tall, weather systems a few times wider.
  const float H = float(n.y - 1) * p.cellSize;
  const float weatherScale = 1.0f / (3.0f * H), shapeScale = 1.0f / (1.1f * H), billowScale = 1.0f / (0.6f * H),
              erosionScale = 1.0f / (0.18f * H);
  const uint32_t seed = p.seed * 0x9e3779b9u;
  const float coverage = std::clamp(p.coverage, 0.0f, 1.0f);
  std::vector<float>& density = field->density();

  parallelFor(0, n.z, 1, [&](IndexRange range) {
    std::vector<float> cover(size_t(n.x));
    for (int k = range.begin(); k != range.end(); ++k) {
      const float Z = float(k) * p.cellSize;
      const float v = float(k) / float(n.z - 1);
      for (int i = 0; i < n.x; ++i) {
        const float X = float(i) * p.cellSize;
        const float u = float(i) / float(n.x - 1);
        // The weather map: where clouds form, faded out at the lattice's sides.
        const float w = 0.5f + 0.75f * fbm2(X * weatherScale, Z * weatherScale, seed ^ 0x51ed27u, 3);
        const float side = smoothstep(0.0f, 0.08f, std::min(u, 1.0f - u)) * smoothstep(0.0f, 0.08f, std::min(v, 1.0f - v));
        cover[size_t(i)] = smoothstep(1.0f - coverage - 0.12f, 1.0f - coverage + 0.12f, w) * side;
      }
      for (int j = 0; j < n.y; ++j) {
        const float Y = float(j) * p.cellSize;
        const float h = float(j) / float(n.y - 1);
        for (int i = 0; i < n.x; ++i) {
          float& out = density[field->index(i, j, k)];
          out = 0.0f;
          const float c = cover[size_t(i)];
          // Flat bases, rounded tops, taller where the weather is denser.
          const float top = 0.35f + 0.6f * c;
          const float profile = smoothstep(0.02f, 0.1f, h) * (1.0f - smoothstep(0.55f * top, top, h));
          const float envelope = c * profile;
          if (envelope <= 0.3f) continue;  // no noise can lift it above the threshold below
          const float X = float(i) * p.cellSize;
          const float shape = 0.5f + 0.5f * fbm3(X * shapeScale, Y * shapeScale, Z * shapeScale, seed ^ 0xa511e9u, 4);
          const float billow = 1.0f - std::min(worley3(X * billowScale, Y * billowScale, Z * billowScale, seed ^ 0x3c6ef3u), 1.0f);
          const float base = envelope * (0.55f * shape + 0.45f * billow + 0.25f);
          float d = (base - 0.45f) / 0.55f;
          if (d <= 0.0f) continue;
          // Wispy edges: finer cells eat into the thin parts.
          const float e = std::min(worley3(X * erosionScale, Y * erosionScale, Z * erosionScale, seed ^ 0x1b873u), 1.0f);
          d -= 0.35f * (1.0f - std::min(d, 1.0f)) * (1.0f - e);
          out = std::clamp(d, 0.0f, 1.0f);
        }
      }
    }
  });
  field->updateRanges();
  if (!(field->maxDensity() > 0.0f))
    return Error(name, "", "the field is empty (raise 'coverage' or use a thicker lattice)");
  return field;
}

}  // namespace nimbus
