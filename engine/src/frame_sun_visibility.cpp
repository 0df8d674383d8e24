#include "frame_sun_visibility.h"

#include "nimbus/engine/parallel.h"
#include "nimbus/engine/simd.h"

#include "embree_surfaces.h"
#include "sun_space_simd.h"

#include <immintrin.h>

#include <algorithm>
#include <cmath>

namespace nimbus {

namespace {

Aabb sceneBounds(RTCScene scene) {
  if (!scene) return {};
  RTCBounds b;
  rtcGetSceneBounds(scene, &b);
  Aabb box{vec3(b.lower_x, b.lower_y, b.lower_z), vec3(b.upper_x, b.upper_y, b.upper_z)};
  return box;
}

// Whether the footprints of two sun-space extents overlap across the sun
// and the caster reaches further towards the sun than the box's lowest point.
bool mayCover(const vec3& casterLo, const vec3& casterHi, const vec3& boxLo, const vec3& boxHi) {
  return casterLo.x <= boxHi.x && boxLo.x <= casterHi.x && casterLo.y <= boxHi.y && boxLo.y <= casterHi.y &&
         casterHi.z > boxLo.z;
}

}  // namespace

SurfaceShadowMap SurfaceShadowMap::build(const EmbreeSurfaces& surfaces, const vec3& towardsSun, const Aabb& region,
                                         int resolution) {
  SurfaceShadowMap m;
  RTCScene scene = surfaces.empty() ? nullptr : surfaces.scene();
  const Aabb all = sceneBounds(scene);
  if (!scene || region.empty() || all.empty() || resolution < 1) return m;
  sunSpaceBasis(towardsSun, m.u_, m.v_, m.w_);
  vec3 lo, hi, sceneLo, sceneHi;
  sunSpaceBounds(region, m.u_, m.v_, m.w_, lo, hi);
  sunSpaceBounds(all, m.u_, m.v_, m.w_, sceneLo, sceneHi);
  m.n_ = resolution;
  m.u0_ = lo.x;
  m.v0_ = lo.y;
  m.du_ = std::max(1e-6f, (hi.x - lo.x) / float(resolution));
  m.dv_ = std::max(1e-6f, (hi.y - lo.y) / float(resolution));
  // The planes take the slope; what is left is curvature within a texel and
  // between neighbours (the filter's). One texel was measured best against
  // exact rays on the default and terrain scenes (docs/accuracy.md):
  // planes with 0.5 texels, or a constant bias of 1-2 texels without planes,
  // err 1.3-3x more at 512^2 and 2048^2.
  m.bias_ = 1.0f * std::max(m.du_, m.dv_) + 1e-5f * std::max(std::abs(sceneHi.z), std::abs(lo.z));
  m.texels_.assign(size_t(resolution) * size_t(resolution), Texel{});
  const float margin = 1e-3f * (sceneHi.z - lo.z) + 1.0f;
  const float start = sceneHi.z + margin, length = start - lo.z + margin;
  if (!(length > 0.0f)) return m;
  // Parallel rays in 4 x 4 texel packets (coherent: Embree's packet
  // traversal), block rows in parallel.
  const int blocks = (resolution + 3) / 4;
  parallelFor(0, blocks, 1, [&](IndexRange rows) {
    for (int bj = rows.begin(); bj != rows.end(); ++bj)
      for (int bi = 0; bi < blocks; ++bi) {
        alignas(64) int valid[16];
        alignas(64) RTCRayHit16 rh;
        for (int lane = 0; lane < 16; ++lane) {
          const int i = 4 * bi + lane % 4, j = 4 * bj + lane / 4;
          valid[lane] = i < resolution && j < resolution ? -1 : 0;
          const float u = m.u0_ + (float(i) + 0.5f) * m.du_, v = m.v0_ + (float(j) + 0.5f) * m.dv_;
          const vec3 o = u * m.u_ + v * m.v_ + start * m.w_;
          rh.ray.org_x[lane] = o.x;
          rh.ray.org_y[lane] = o.y;
          rh.ray.org_z[lane] = o.z;
          rh.ray.dir_x[lane] = -m.w_.x;
          rh.ray.dir_y[lane] = -m.w_.y;
          rh.ray.dir_z[lane] = -m.w_.z;
          rh.ray.tnear[lane] = 0.0f;
          rh.ray.tfar[lane] = length;
          rh.ray.time[lane] = 0.0f;
          rh.ray.mask[lane] = 0xffffffffu;
          rh.ray.id[lane] = unsigned(lane);
          rh.ray.flags[lane] = 0;
          rh.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
          rh.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
        }
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        rtcIntersect16(valid, scene, &ctx, &rh);
        for (int lane = 0; lane < 16; ++lane) {
          if (!valid[lane] || rh.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) continue;
          const int i = 4 * bi + lane % 4, j = 4 * bj + lane / 4;
          Texel& t = m.texels_[size_t(j) * size_t(resolution) + size_t(i)];
          t.w = start - rh.ray.tfar[lane];
          // The plane n . (p - hit) = 0 as w(u, v); slopes beyond 4 (76
          // degrees from facing the sun) are clamped: such surfaces are
          // edge-on and their texels' depths are what counts.
          const vec3 n = surfaces.instance(rh.hit.instID[0][lane]).normalToWorld *
                         vec3(rh.hit.Ng_x[lane], rh.hit.Ng_y[lane], rh.hit.Ng_z[lane]);
          const float nu = glm::dot(n, m.u_), nv = glm::dot(n, m.v_), nw = glm::dot(n, m.w_);
          if (std::abs(nw) > 1e-12f) {
            t.dwdu = std::clamp(-nu / nw, -4.0f, 4.0f);
            t.dwdv = std::clamp(-nv / nw, -4.0f, 4.0f);
          }
        }
      }
  });
  return m;
}

float SurfaceShadowMap::visibility(const vec3& p) const {
  if (n_ == 0) return 1.0f;
  const float fu = (glm::dot(p, u_) - u0_) / du_ - 0.5f, fv = (glm::dot(p, v_) - v0_) / dv_ - 0.5f;
  if (!(fu >= -0.5f && fu <= float(n_) - 0.5f && fv >= -0.5f && fv <= float(n_) - 0.5f)) return 1.0f;
  const float w = glm::dot(p, w_) + bias_;
  const float cu = std::clamp(fu, 0.0f, float(n_ - 1)), cv = std::clamp(fv, 0.0f, float(n_ - 1));
  const int i0 = std::min(int(cu), std::max(0, n_ - 2)), j0 = std::min(int(cv), std::max(0, n_ - 2));
  const int i1 = std::min(i0 + 1, n_ - 1), j1 = std::min(j0 + 1, n_ - 1);
  const float au = cu - float(i0), av = cv - float(j0);
  // Each texel's surface plane at p's (u, v) (offsets in texels from its centre).
  auto lit = [&](int i, int j) {
    const Texel& t = texels_[size_t(j) * size_t(n_) + size_t(i)];
    return w >= t.w + t.dwdu * (fu - float(i)) * du_ + t.dwdv * (fv - float(j)) * dv_ ? 1.0f : 0.0f;
  };
  return (1.0f - av) * ((1.0f - au) * lit(i0, j0) + au * lit(i1, j0)) + av * ((1.0f - au) * lit(i0, j1) + au * lit(i1, j1));
}

void SurfaceShadowMap::visibility8(const float x[8], const float y[8], const float z[8], float out[8]) const {
  const __m256 one = _mm256_set1_ps(1.0f), zero = _mm256_setzero_ps();
  if (n_ == 0) {
    _mm256_storeu_ps(out, one);
    return;
  }
  const __m256 px = _mm256_loadu_ps(x), py = _mm256_loadu_ps(y), pz = _mm256_loadu_ps(z);
  simd::SunSpaceCell8 cell;
  if (!simd::sunSpaceCell8(px, py, pz, u_, v_, u0_, v0_, du_, dv_, n_, cell)) {
    _mm256_storeu_ps(out, one);
    return;
  }
  const __m256 on = cell.on, fu = cell.fu, fv = cell.fv, au = cell.au, av = cell.av;
  const __m256 w = _mm256_add_ps(simd::dot8(px, py, pz, w_), _mm256_set1_ps(bias_));
  static_assert(sizeof(Texel) == 3 * sizeof(float));
  const float* texels = &texels_[0].w;
  const __m256 duV = _mm256_set1_ps(du_), dvV = _mm256_set1_ps(dv_);
  auto lit = [&](__m256i i, __m256i j) {
    // Lanes off the map gather nothing (their indices may be anything).
    const __m256i first = _mm256_mullo_epi32(_mm256_add_epi32(_mm256_mullo_epi32(j, _mm256_set1_epi32(n_)), i),
                                             _mm256_set1_epi32(3));
    const __m256 tw = _mm256_mask_i32gather_ps(zero, texels, first, on, 4);
    const __m256 tu = _mm256_mask_i32gather_ps(zero, texels + 1, first, on, 4);
    const __m256 tv = _mm256_mask_i32gather_ps(zero, texels + 2, first, on, 4);
    const __m256 plane = _mm256_add_ps(
        _mm256_add_ps(tw, _mm256_mul_ps(_mm256_mul_ps(tu, _mm256_sub_ps(fu, _mm256_cvtepi32_ps(i))), duV)),
        _mm256_mul_ps(_mm256_mul_ps(tv, _mm256_sub_ps(fv, _mm256_cvtepi32_ps(j))), dvV));
    return _mm256_and_ps(_mm256_cmp_ps(w, plane, _CMP_GE_OQ), one);
  };
  const __m256 gu = _mm256_sub_ps(one, au), gv = _mm256_sub_ps(one, av);
  const __m256 row0 = _mm256_add_ps(_mm256_mul_ps(gu, lit(cell.i0, cell.j0)), _mm256_mul_ps(au, lit(cell.i1, cell.j0)));
  const __m256 row1 = _mm256_add_ps(_mm256_mul_ps(gu, lit(cell.i0, cell.j1)), _mm256_mul_ps(au, lit(cell.i1, cell.j1)));
  const __m256 seen = _mm256_add_ps(_mm256_mul_ps(gv, row0), _mm256_mul_ps(av, row1));
  _mm256_storeu_ps(out, _mm256_blendv_ps(one, seen, on));
}

float SurfaceShadowMap::highestOver(const Aabb& box) const {
  if (n_ == 0 || box.empty()) return -INFINITY;
  vec3 lo, hi;
  sunSpaceBounds(box, u_, v_, w_, lo, hi);
  const int i0 = std::max(0, int(std::floor((lo.x - u0_) / du_)) - 1);
  const int i1 = std::min(n_ - 1, int(std::floor((hi.x - u0_) / du_)) + 1);
  const int j0 = std::max(0, int(std::floor((lo.y - v0_) / dv_)) - 1);
  const int j1 = std::min(n_ - 1, int(std::floor((hi.y - v0_) / dv_)) + 1);
  float top = -INFINITY;
  // A texel's plane can reach 1.5 texels x the largest slope above its centre.
  const float reach = 1.5f * 4.0f * std::max(du_, dv_);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) top = std::max(top, texels_[size_t(j) * size_t(n_) + size_t(i)].w + reach);
  return top;
}

FrameSunVisibility::FrameSunVisibility(const vec3& towardsSun, LightShafts mode, RTCScene scene,
                             std::shared_ptr<const SurfaceShadowMap> map, std::vector<ShadowCaster> casters)
    : sun_(glm::normalize(towardsSun)), mode_(mode), scene_(scene), map_(std::move(map)), casters_(std::move(casters)) {
  if (scene_) {
    rtcRetainScene(scene_);
    sceneBounds_ = sceneBounds(scene_);
  }
}

FrameSunVisibility::~FrameSunVisibility() {
  if (scene_) rtcReleaseScene(scene_);
}

bool FrameSunVisibility::mayShadow(const Aabb& box, const Medium* self) const {
  if (box.empty()) return false;
  vec3 u, v, w, lo, hi;
  sunSpaceBasis(sun_, u, v, w);
  sunSpaceBounds(box, u, v, w, lo, hi);
  if (mode_ != LightShafts::Exact && map_) {
    if (map_->highestOver(box) + 1e-3f * (1.0f + std::abs(lo.z)) > lo.z) return true;
  } else if (scene_ && !sceneBounds_.empty()) {
    vec3 sLo, sHi;
    sunSpaceBounds(sceneBounds_, u, v, w, sLo, sHi);
    if (mayCover(sLo, sHi, lo, hi)) return true;
  }
  for (const ShadowCaster& c : casters_) {
    if (c.medium == self) continue;
    vec3 cLo, cHi;
    sunSpaceBounds(c.medium->bounds(), u, v, w, cLo, cHi);
    if (mayCover(cLo, cHi, lo, hi)) return true;
  }
  return false;
}

double FrameSunVisibility::othersOpticalDepth(const vec3& p, const Medium* self) const {
  double tau = 0.0;
  const Ray toSun{p, sun_};
  for (const ShadowCaster& c : casters_) {
    if (c.medium == self) continue;
    if (mode_ != LightShafts::Exact && c.map) {
      tau += c.map->opticalDepth(p);
    } else {
      float a, b;
      if (intersectAabb(toSun, c.medium->bounds(), 0.0f, kInfinity, a, b)) tau += c.medium->opticalDepth(toSun, a, b);
    }
  }
  return tau;
}

float FrameSunVisibility::visibility(const vec3& p, const Medium* self) const {
  float seen = 1.0f;
  if (mode_ != LightShafts::Exact) {
    if (map_) seen = map_->visibility(p);
  } else if (scene_) {
    // Offset past the rounding of points that lie on a surface (fog on the ground).
    const float scale = 1.0f + std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)});
    if (occluded(scene_, p, sun_, 2e-5f * scale)) seen = 0.0f;
  }
  if (!(seen > 0.0f)) return 0.0f;
  const double tau = othersOpticalDepth(p, self);
  return tau == 0.0 ? seen : seen * float(std::exp(-tau));  // exp(-0) = 1: the same bits
}

void FrameSunVisibility::visibility8(const float x[8], const float y[8], const float z[8], unsigned lanes,
                                     const Medium* self, float out[8]) const {
  if (mode_ == LightShafts::Exact || !map_) {
    SunVisibility::visibility8(x, y, z, lanes, self, out);
    return;
  }
  float seen[8];
  map_->visibility8(x, y, z, seen);
  for (unsigned m = lanes; m != 0; m &= m - 1) {  // the rest of visibility(), lane by lane
    const int k = __builtin_ctz(m);
    if (!(seen[k] > 0.0f)) {
      out[k] = 0.0f;
      continue;
    }
    const double tau = othersOpticalDepth(vec3(x[k], y[k], z[k]), self);
    out[k] = tau == 0.0 ? seen[k] : seen[k] * float(std::exp(-tau));
  }
}

}  // namespace nimbus
