#include "nimbus/clouds/cloud.h"

#include "nimbus/engine/parallel.h"

namespace nimbus {

void lightCloudPaper(CloudField& field, const vec3& towardsSun, float ambient) {
  const glm::ivec3 n = field.dims();
  const vec3 l = glm::normalize(towardsSun);
  const std::vector<float>& f = field.density();
  std::vector<float>& g = field.light();
  const float fmax = std::max(field.maxDensity(), 1e-30f);
  parallelFor(0, n.z, 1, [&](IndexRange r) {
    for (int z = r.begin(); z != r.end(); ++z)
      for (int y = 0; y < n.y; ++y)
        for (int x = 0; x < n.x; ++x) {
          auto at = [&](int i, int j, int k) {
            return f[field.index(std::clamp(i, 0, n.x - 1), std::clamp(j, 0, n.y - 1), std::clamp(k, 0, n.z - 1))];
          };
          const vec3 grad(at(x + 1, y, z) - at(x - 1, y, z), at(x, y + 1, z) - at(x, y - 1, z),
                          at(x, y, z + 1) - at(x, y, z - 1));
          const float len = glm::length(grad);
          // Homogeneous regions have no normal: half the diffuse light.
          const float w = std::clamp(len / (0.02f * fmax), 0.0f, 1.0f);
          const float diffuse = len > 0.0f ? std::max(0.0f, glm::dot(-grad / len, l)) : 0.5f;
          g[field.index(x, y, z)] = ambient + (1.0f - ambient) * glm::mix(0.5f, diffuse, w);
        }
  });
  field.updateRanges();
}

void lightCloudSingleScattering(CloudField& field, const vec3& towardsSun, float ambient, float extinctionPerCell,
                                float densityThreshold) {
  const glm::ivec3 n = field.dims();
  const vec3 l = glm::normalize(towardsSun);
  const vec3 al = glm::abs(l);
  const int axis = al.x >= al.y && al.x >= al.z ? 0 : (al.y >= al.z ? 1 : 2);
  const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
  // One slice towards the sun: offset in the other two axes, and the path length.
  const int stepK = l[axis] > 0.0f ? 1 : -1;
  const vec2 offset(l[a1] / al[axis], l[a2] / al[axis]);
  const float pathCells = 1.0f / al[axis];
  const float fmax = std::max(field.maxDensity(), 1e-30f);
  const float f0 = densityThreshold * fmax;
  const float scale = 1.0f / std::max(fmax - f0, 1e-30f);
  const std::vector<float>& f = field.density();
  std::vector<float>& g = field.light();
  const int K = n[axis], A = n[a1], B = n[a2];
  auto pointIndex = [&](int k, int a, int b) {
    glm::ivec3 p;
    p[axis] = k;
    p[a1] = a;
    p[a2] = b;
    return field.index(p);
  };
  std::vector<float> previous(size_t(A) * size_t(B), 1.0f), current(previous.size()), prevK(previous.size(), 0.0f),
      curK(previous.size());
  // From the slice nearest the sun, away from it.
  for (int step = 0; step < K; ++step) {
    const int k = stepK > 0 ? K - 1 - step : step;
    parallelFor(0, B, 1, [&](IndexRange r) {
      for (int b = r.begin(); b != r.end(); ++b)
        for (int a = 0; a < A; ++a) {
          const size_t i = size_t(b) * size_t(A) + size_t(a);
          const float kHere = std::max(f[pointIndex(k, a, b)] - f0, 0.0f) * scale;
          curK[i] = kHere;
          if (step == 0) {
            current[i] = 1.0f;  // nothing between this slice and the sun
            continue;
          }
          // Where the sun ray through this point crossed the previous slice.
          const float pa = float(a) + offset.x, pb = float(b) + offset.y;
          float T = 1.0f, kPrev = 0.0f;
          if (pa >= 0.0f && pb >= 0.0f && pa <= float(A - 1) && pb <= float(B - 1)) {
            const int ia = std::min(int(pa), A - 2), ib = std::min(int(pb), B - 2);
            const float fa = pa - float(ia), fb = pb - float(ib);
            auto bil = [&](const std::vector<float>& v) {
              const size_t j = size_t(ib) * size_t(A) + size_t(ia);
              return glm::mix(glm::mix(v[j], v[j + 1], fa), glm::mix(v[j + size_t(A)], v[j + size_t(A) + 1], fa), fb);
            };
            T = bil(previous);
            kPrev = bil(prevK);
          }
          current[i] = T * std::exp(-extinctionPerCell * pathCells * 0.5f * (kHere + kPrev));
        }
    });
    for (int b = 0; b < B; ++b)
      for (int a = 0; a < A; ++a) {
        const size_t i = size_t(b) * size_t(A) + size_t(a);
        g[pointIndex(k, a, b)] = ambient + (1.0f - ambient) * current[i];
      }
    std::swap(previous, current);
    std::swap(prevK, curK);
  }
  field.updateRanges();
}

}  // namespace nimbus
