#include "nimbus/terrain/horizon_map.h"

#include <algorithm>
#include <cmath>

#include "nimbus/engine/parallel.h"

namespace nimbus {

bool HorizonMap::gridFor(const HeightField& field, const vec3& sun, Grid& g) {
  const float horizontal = std::sqrt(sun.x * sun.x + sun.z * sun.z);
  if (!(horizontal > 1e-6f)) return false;
  g.along = vec2(sun.x, sun.z) / horizontal;
  g.across = vec2(-g.along.y, g.along.x);
  const vec2 spacing = field.spacing(), extent = field.extent();
  g.step = std::min(spacing.x, spacing.y);
  float uMin = kInfinity, uMax = -kInfinity, vMin = kInfinity, vMax = -kInfinity;
  for (const vec2 c : {vec2(0.0f), vec2(extent.x, 0.0f), vec2(0.0f, extent.y), extent}) {
    const float u = glm::dot(c, g.along), v = glm::dot(c, g.across);
    uMin = std::min(uMin, u);
    uMax = std::max(uMax, u);
    vMin = std::min(vMin, v);
    vMax = std::max(vMax, v);
  }
  g.u0 = uMin;
  g.v0 = vMin;
  g.nu = int(std::ceil((uMax - uMin) / g.step)) + 1;
  g.nv = int(std::ceil((vMax - vMin) / g.step)) + 1;
  return true;
}

glm::ivec2 HorizonMap::gridSizeFor(const HeightField& field, const vec3& directionToSun) {
  Grid g;
  return gridFor(field, directionToSun, g) ? glm::ivec2(g.nu, g.nv) : glm::ivec2(0);
}

HorizonMap HorizonMap::build(const HeightField& field, const vec3& directionToSun) {
  HorizonMap m;
  m.sun_ = directionToSun;
  if (!gridFor(field, directionToSun, m.grid_)) return m;  // overhead: every point sees the sun
  m.overhead_ = false;
  const float horizontal = std::sqrt(directionToSun.x * directionToSun.x + directionToSun.z * directionToSun.z);
  m.tanSun_ = directionToSun.y / horizontal;
  const Grid& g = m.grid_;
  const vec2 spacing = field.spacing(), extent = field.extent();
  m.tangent_.assign(size_t(g.nu) * size_t(g.nv), kNoHorizon);

  parallelFor(0, g.nv, 16, [&](IndexRange r) {
    struct Point {
      float u, h;
    };
    std::vector<Point> hull;  // upper hull of the profile ahead; back() is the nearest
    for (int iv = r.begin(); iv != r.end(); ++iv) {
      hull.clear();
      float* line = &m.tangent_[size_t(iv) * size_t(g.nu)];
      for (int iu = g.nu - 1; iu >= 0; --iu) {  // from the sunward end
        const vec2 p = g.position(iu, iv);
        if (!(p.x >= 0.0f && p.y >= 0.0f && p.x <= extent.x && p.y <= extent.y)) continue;
        const float u = g.u0 + float(iu) * g.step;
        const float h = field.sample(p.x / spacing.x, p.y / spacing.y);
        // Seen from p, the hull's slopes rise to its tangent point and fall
        // after: drop the near points below the line from p to the one behind
        // (slopes compared without dividing: every q.u - u is positive).
        while (hull.size() >= 2) {
          const Point& far = hull[hull.size() - 2];
          const Point& near = hull.back();
          if ((far.h - h) * (near.u - u) < (near.h - h) * (far.u - u)) break;
          hull.pop_back();
        }
        if (!hull.empty()) line[iu] = (hull.back().h - h) / (hull.back().u - u);
        hull.push_back(Point{u, h});
      }
    }
  });
  return m;
}

float HorizonMap::tangent(float x, float z) const {
  const Grid& g = grid_;
  if (g.nu == 0) return kNoHorizon;
  const vec2 p(x, z);
  const float fu = std::clamp((glm::dot(p, g.along) - g.u0) / g.step, 0.0f, float(g.nu - 1));
  const float fv = std::clamp((glm::dot(p, g.across) - g.v0) / g.step, 0.0f, float(g.nv - 1));
  const int iu = std::min(int(fu), std::max(0, g.nu - 2)), iv = std::min(int(fv), std::max(0, g.nv - 2));
  const float du = fu - float(iu), dv = fv - float(iv);
  const int iu1 = std::min(iu + 1, g.nu - 1), iv1 = std::min(iv + 1, g.nv - 1);
  const float t[4] = {at(iu, iv), at(iu1, iv), at(iu, iv1), at(iu1, iv1)};
  const float w[4] = {(1.0f - du) * (1.0f - dv), du * (1.0f - dv), (1.0f - du) * dv, du * dv};
  // Bilinear among the points with a horizon (off the field or with nothing
  // ahead, a point has none).
  float sum = 0.0f, weight = 0.0f;
  for (int k = 0; k < 4; ++k)
    if (t[k] != kNoHorizon && w[k] > 0.0f) {
      sum += w[k] * t[k];
      weight += w[k];
    }
  return weight > 0.0f ? sum / weight : kNoHorizon;
}

}  // namespace nimbus
