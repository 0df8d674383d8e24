#include "nimbus/media/tetrahedra.h"

#include "nimbus/engine/parallel.h"
#include "nimbus/engine/simd.h"

#include <immintrin.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>

namespace nimbus {

// ================================================================ cubes
namespace cube {

namespace {
constexpr int kEven[4] = {0, 3, 5, 6};  // corners with an even number of set bits
constexpr int kOdd[4] = {1, 2, 4, 7};
}  // namespace

const int* centralCorners(int parity) { return parity ? kOdd : kEven; }
const int* cornerTetCorners(int parity) { return parity ? kEven : kOdd; }

void cornerTet(int corner, int out[4]) {
  out[0] = corner;
  out[1] = corner ^ 1;
  out[2] = corner ^ 2;
  out[3] = corner ^ 4;
}

namespace {
// |u - c|_1 inside the unit cube.
float l1(int c, const vec3& u) {
  return ((c & 1) ? 1.0f - u.x : u.x) + ((c & 2) ? 1.0f - u.y : u.y) + ((c & 4) ? 1.0f - u.z : u.z);
}
}  // namespace

int tetOf(int parity, const vec3& u) {
  const int* owners = cornerTetCorners(parity);
  for (int i = 0; i < 4; ++i)
    if (l1(owners[i], u) < 1.0f) return i;
  return 4;
}

float evaluate(const float v[8], int parity, const vec3& u) {
  const int t = tetOf(parity, u);
  if (t < 4) {
    const int c = cornerTetCorners(parity)[t];
    const vec3 d(((c & 1) ? 1.0f - u.x : u.x), ((c & 2) ? 1.0f - u.y : u.y), ((c & 4) ? 1.0f - u.z : u.z));
    return v[c] + (v[c ^ 1] - v[c]) * d.x + (v[c ^ 2] - v[c]) * d.y + (v[c ^ 4] - v[c]) * d.z;
  }
  // The central tetrahedron: the linear function through its 4 corners. For
  // parity 1 mirror x (corner c -> c ^ 1) onto the parity-0 layout.
  const int m = parity ? 1 : 0;
  const float f0 = v[0 ^ m], f3 = v[3 ^ m], f5 = v[5 ^ m], f6 = v[6 ^ m];
  const float x = parity ? 1.0f - u.x : u.x;
  const float b = 0.5f * (f3 + f5 - f6 - f0), g = 0.5f * (f3 + f6 - f5 - f0), d = 0.5f * (f5 + f6 - f3 - f0);
  return f0 + b * x + g * u.y + d * u.z;
}

int splitRay(int parity, const vec3& o, const vec3& dir, float t0, float t1, Piece out[5]) {
  float cuts[6];
  int n = 0;
  cuts[n++] = t0;
  const int* owners = cornerTetCorners(parity);
  for (int i = 0; i < 4; ++i) {
    const int c = owners[i];
    // l1(c, u) = sum c_a + sum s_a u_a with s_a = c_a ? -1 : 1; its crossing of 1.
    const vec3 s(((c & 1) ? -1.0f : 1.0f), ((c & 2) ? -1.0f : 1.0f), ((c & 4) ? -1.0f : 1.0f));
    const float base = float(((c & 1) ? 1 : 0) + ((c & 2) ? 1 : 0) + ((c & 4) ? 1 : 0));
    const float slope = glm::dot(s, dir);
    if (std::abs(slope) < 1e-30f) continue;
    const float t = (1.0f - base - glm::dot(s, o)) / slope;
    if (t > t0 && t < t1) cuts[n++] = t;
  }
  for (int i = 2; i < n; ++i)  // insertion sort of the (at most 4) crossings
    for (int j = i; j > 1 && cuts[j] < cuts[j - 1]; --j) std::swap(cuts[j], cuts[j - 1]);
  cuts[n++] = t1;
  int pieces = 0;
  for (int i = 0; i + 1 < n; ++i) {
    if (!(cuts[i + 1] > cuts[i])) continue;
    const float mid = 0.5f * (cuts[i] + cuts[i + 1]);
    const int tet = tetOf(parity, glm::clamp(o + mid * dir, vec3(0.0f), vec3(1.0f)));
    if (pieces > 0 && out[pieces - 1].tet == tet) {
      out[pieces - 1].t1 = cuts[i + 1];
    } else {
      out[pieces++] = Piece{cuts[i], cuts[i + 1], tet};
    }
  }
  return pieces;
}

}  // namespace cube

// ================================================================ tetrahedra

bool crossTetrahedron(const Tetrahedron& tet, const Ray& ray, float tMin, float tMax, TetCrossing& out) {
  // Each face plane, oriented towards the opposite vertex; clip [tMin, tMax].
  float t0 = tMin, t1 = tMax;
  float num[4], slope[4], denom[4];
  for (int i = 0; i < 4; ++i) {
    const vec3& a = tet.v[(i + 1) % 4].position;
    const vec3& b = tet.v[(i + 2) % 4].position;
    const vec3& c = tet.v[(i + 3) % 4].position;
    vec3 n = glm::cross(b - a, c - a);
    float dv = glm::dot(n, tet.v[i].position - a);
    if (dv < 0.0f) {
      n = -n;
      dv = -dv;
    }
    if (!(dv > 0.0f)) return false;  // degenerate
    num[i] = glm::dot(n, ray.origin - a);
    slope[i] = glm::dot(n, ray.direction);
    denom[i] = dv;
    if (std::abs(slope[i]) < 1e-30f) {
      if (num[i] < 0.0f) return false;
      continue;
    }
    const float t = -num[i] / slope[i];
    if (slope[i] > 0.0f)
      t0 = std::max(t0, t);
    else
      t1 = std::min(t1, t);
  }
  if (!(t1 > t0)) return false;
  // Barycentric coordinate i = signed distance to face i over the vertex's.
  auto attributes = [&](float t, float& s, float& k, float& sun) {
    s = 0.0f;
    k = 0.0f;
    sun = 0.0f;
    float sum = 0.0f;
    float w[4];
    for (int i = 0; i < 4; ++i) {
      w[i] = std::max(0.0f, (num[i] + t * slope[i]) / denom[i]);
      sum += w[i];
    }
    for (int i = 0; i < 4; ++i) {
      s += w[i] / sum * tet.v[i].s;
      k += w[i] / sum * tet.v[i].k;
      sun += w[i] / sum * tet.v[i].sun;
    }
  };
  out.tEnter = t0;
  out.tExit = t1;
  attributes(t0, out.sFront, out.kFront, out.sunFront);
  attributes(t1, out.sBack, out.kBack, out.sunBack);
  return true;
}

namespace {

TetVertex lerpVertex(const TetVertex& a, const TetVertex& b, float t) {
  return TetVertex{glm::mix(a.position, b.position, t), a.s + t * (b.s - a.s), a.k + t * (b.k - a.k),
                   a.sun + t * (b.sun - a.sun)};
}

void prismToTets(const TetVertex p[3], const TetVertex q[3], std::vector<Tetrahedron>& out) {
  // Bottom p0 p1 p2, top q0 q1 q2 (q_i above p_i): three tetrahedra.
  out.push_back(Tetrahedron{{p[0], p[1], p[2], q[0]}});
  out.push_back(Tetrahedron{{p[1], p[2], q[0], q[1]}});
  out.push_back(Tetrahedron{{p[2], q[0], q[1], q[2]}});
}

}  // namespace

void clipTetrahedron(const Tetrahedron& tet, const vec3& n, float d, std::vector<Tetrahedron>& out) {
  float dist[4];
  int in[4], outside[4], ni = 0, no = 0;
  for (int i = 0; i < 4; ++i) {
    dist[i] = glm::dot(n, tet.v[i].position) - d;
    if (dist[i] >= 0.0f)
      in[ni++] = i;
    else
      outside[no++] = i;
  }
  if (ni == 4) {
    out.push_back(tet);
    return;
  }
  if (ni == 0) return;
  auto cut = [&](int a, int b) { return lerpVertex(tet.v[a], tet.v[b], dist[a] / (dist[a] - dist[b])); };
  if (ni == 1) {  // a small tetrahedron at the inside vertex
    const int a = in[0];
    out.push_back(Tetrahedron{{tet.v[a], cut(a, outside[0]), cut(a, outside[1]), cut(a, outside[2])}});
  } else if (ni == 3) {  // a prism: the inside face and its cut copy towards the outside vertex
    const int o = outside[0];
    const TetVertex p[3] = {tet.v[in[0]], tet.v[in[1]], tet.v[in[2]]};
    const TetVertex q[3] = {cut(in[0], o), cut(in[1], o), cut(in[2], o)};
    prismToTets(p, q, out);
  } else {  // two in, two out: a prism between the edges' cuts
    const int a = in[0], b = in[1], c = outside[0], e = outside[1];
    const TetVertex p[3] = {tet.v[a], cut(a, c), cut(a, e)};
    const TetVertex q[3] = {tet.v[b], cut(b, c), cut(b, e)};
    prismToTets(p, q, out);
  }
}

// ================================================================ projection

float ProjectionLight::meanVisibility(const Ray& ray, float t, float length) const {
  const int n = std::clamp(int(std::ceil(length / spacing)), 1, std::max(1, maxSamples));
  float sum = 0.0f;
  for (int i = 0; i < n; ++i) sum += sun->visibility(ray.origin + (t + length * (float(i) + 0.5f) / float(n)) * ray.direction, self);
  return sum / float(n);
}

void ProjectionLight::meanVisibility8(const vec3& origin, const float dx[8], const float dy[8], const float dz[8],
                                      const float t[8], const float length[8], unsigned lanes, float out[8]) const {
  int n[8] = {}, most = 0;
  float sum[8] = {};
  for (unsigned m = lanes; m != 0; m &= m - 1) {
    const int k = __builtin_ctz(m);
    n[k] = std::clamp(int(std::ceil(length[k] / spacing)), 1, std::max(1, maxSamples));
    most = std::max(most, n[k]);
  }
  for (int i = 0; i < most; ++i) {
    alignas(32) float x[8] = {}, y[8] = {}, z[8] = {}, seen[8] = {};
    unsigned asking = 0;
    for (unsigned m = lanes; m != 0; m &= m - 1) {
      const int k = __builtin_ctz(m);
      if (i >= n[k]) continue;
      asking |= 1u << k;
      // meanVisibility's point: origin + (t + length (i + 1/2) / n) direction.
      const float s = t[k] + length[k] * (float(i) + 0.5f) / float(n[k]);
      x[k] = origin.x + s * dx[k];
      y[k] = origin.y + s * dy[k];
      z[k] = origin.z + s * dz[k];
    }
    sun->visibility8(x, y, z, asking, self, seen);
    for (unsigned m = asking; m != 0; m &= m - 1) {
      const int k = __builtin_ctz(m);
      sum[k] += seen[k];
    }
  }
  for (unsigned m = lanes; m != 0; m &= m - 1) {
    const int k = __builtin_ctz(m);
    out[k] = sum[k] / float(n[k]);
  }
}

void ProjectionBuffer::reset(int w, int h) {
  width = w;
  height = h;
  factor = 1;
  fullWidth = w;
  fullHeight = h;
  endSigma.clear();
  endColor.clear();
  endTransmittance.clear();
  const size_t n = size_t(w) * size_t(h);
  color.assign(n, vec3(0.0f));
  opticalDepth.assign(n, 0.0f);
  transmittance.assign(n, 1.0f);
  tNear.assign(n, kInfinity);
  tFar.assign(n, -kInfinity);
}

vec2 ProjectionBuffer::coarsePosition(float px, float py) const {
  const float f = float(factor);
  return vec2((px - 0.5f * float(fullWidth)) / f + 0.5f * float(width),
              (py - 0.5f * float(fullHeight)) / f + 0.5f * float(height));
}

ProjectionBuffer::Taps ProjectionBuffer::taps(int x, int y, float z) const {
  const vec2 c = coarsePosition(float(x) + fullSubpixel.x, float(y) + fullSubpixel.y) - vec2(0.5f);
  const int x0 = int(std::floor(c.x)), y0 = int(std::floor(c.y));
  const float fx = c.x - float(x0), fy = c.y - float(y0);
  const int xa = std::clamp(x0, 0, width - 1), xb = std::clamp(x0 + 1, 0, width - 1);
  const int ya = std::clamp(y0, 0, height - 1), yb = std::clamp(y0 + 1, 0, height - 1);
  const uint32_t index[4] = {uint32_t(ya * width + xa), uint32_t(ya * width + xb), uint32_t(yb * width + xa),
                             uint32_t(yb * width + xb)};
  const float weight[4] = {(1.0f - fx) * (1.0f - fy), fx * (1.0f - fy), (1.0f - fx) * fy, fx * fy};
  // Relative depth difference: sky (the far plane) against sky is 0, against
  // a surface nearly 1.
  auto difference = [&](float zc) {
    if (zc == z) return 0.0f;
    if (!std::isfinite(zc) || !std::isfinite(z)) return kInfinity;
    return std::abs(zc - z) / std::max(zc, z);
  };
  // The taps on the pixel's own surface, bilinear among themselves: which
  // ones and their sum first, then each written once, normalised (written
  // and read back before the division, the four weights' stores stalled
  // the vector load that divided them).
  bool on[4];
  float sum = 0.0f;
  for (int k = 0; k < 4; ++k) {
    on[k] = weight[k] > 0.0f && difference(surfaceZ[index[k]]) <= kUpsampleDepthTolerance;
    if (on[k]) sum += weight[k];
  }
  Taps t;
  for (int k = 0; k < 4; ++k) {
    if (!on[k]) continue;
    t.index[t.count] = index[k];
    t.weight[t.count] = weight[k] / sum;
    ++t.count;
  }
  return t;
}

bool ProjectionBuffer::segment(const PixelRay& ray, float tMin, float tMax, const vec3& radianceScale,
                               std::vector<MediumSegment>& out, const Aabb* bounds) const {
  if (factor > 1) {
    // tNear, tFar and surfaceZ are view-axis depths; t = z / cos.
    const float cosRay = glm::dot(ray.ray.direction, forward);
    if (!(cosRay > 0.0f) || ray.x >= fullWidth || ray.y >= fullHeight) return true;
    // Coarse pixels reach past the medium's silhouette: a ray that misses
    // its bounds takes nothing, whatever the taps hold, so the answer never
    // depends on whether the renderer's tile around the pixel was culled.
    float boxNear = tMin, boxFar = tMax;
    if (bounds && !intersectAabb(ray.ray, *bounds, tMin, tMax, boxNear, boxFar)) return true;
    const float z = tMax * cosRay;
    const Taps tp = taps(ray.x, ray.y, z);
    if (tp.count == 0) return false;  // no coarse pixel saw this pixel's surface
    // Taps that drew nothing absorbing add nothing (the loop below skips them).
    bool any = false;
    for (int k = 0; k < tp.count; ++k) any |= opticalDepth[tp.index[k]] > 0.0f;
    if (!any) return true;
    // The taps' answers, bilinear, then carried on along this pixel's ray
    // from their surface depth, interpolated in 1 / z (affine in the image
    // on a plane: flat ground needs no carry), to the pixel's own: surface
    // detail finer than a coarse pixel. Taps whose medium went on to their
    // surface (their last stretch ends there) continue, or stop short,
    // homogeneous at that stretch's extinction and colour (first order in
    // the depth difference; exact along a ray through a homogeneous medium).
    float q = 0.0f;
    for (int k = 0; k < tp.count; ++k) q += tp.weight[k] / surfaceZ[tp.index[k]];
    const float zSurface = 1.0f / q;
    const double dt = std::isfinite(z) && std::isfinite(zSurface) ? double(z - zSurface) / double(cosRay) : 0.0;
    const bool carried = !endSigma.empty() && dt != 0.0;
    float tau = 0.0f, zNear = kInfinity, zFar = -kInfinity;
    vec3 c(0.0f);
    for (int k = 0; k < tp.count; ++k) {
      const uint32_t i = tp.index[k];
      if (!(opticalDepth[i] > 0.0f)) continue;
      float tauK = opticalDepth[i], zFarK = tFar[i];
      vec3 cK = color[i];
      const float sigma = carried && zFarK >= surfaceZ[i] * (1.0f - kUpsampleDepthTolerance) ? endSigma[i] : 0.0f;
      if (sigma > 0.0f) {
        const double T = endTransmittance[i];  // std::exp(-double(tauK))
        if (dt >= 0.0) {
          cK += endColor[i] * float(T * -std::expm1(-double(sigma) * dt));
          tauK += float(double(sigma) * dt);
        } else {
          const double cut = std::min(-dt, double(tauK) / double(sigma));
          cK = glm::max(cK - endColor[i] * float(T * std::expm1(double(sigma) * cut)), vec3(0.0f));
          tauK -= float(double(sigma) * cut);
        }
        zFarK = std::max(tNear[i], zFarK + float(dt * double(cosRay)));
      }
      tau += tp.weight[k] * tauK;
      c += tp.weight[k] * cK;
      zNear = std::min(zNear, tNear[i]);
      zFar = std::max(zFar, zFarK);
    }
    if (!(tau > 0.0f)) return true;
    const float a = std::max(boxNear, zNear / cosRay), b = std::min(boxFar, zFar / cosRay);
    if (!(b >= a)) return true;
    out.push_back(MediumSegment{a, b, tau, c * radianceScale});
    return true;
  }
  const size_t pixel = size_t(ray.y) * size_t(width) + size_t(ray.x);
  if (pixel >= color.size() || !(opticalDepth[pixel] > 0.0f)) return true;
  const float a = std::max(tMin, tNear[pixel]), b = std::min(tMax, tFar[pixel]);
  if (!(b >= a)) return true;
  out.push_back(MediumSegment{a, b, opticalDepth[pixel], color[pixel] * radianceScale});
  return true;
}

namespace {

// Interpolated across a triangle, perspective-correctly: each screen
// triangle of the split covers one front face and one back face of the
// tetrahedron, both planar, so 1/z of either face and (attribute)/z are
// exactly linear in screen space. Fragments recover the front and back
// depths and scalars exactly (z = view-axis depth).
struct Attr {
  float qf, qb;    // 1 / z of the front and back points
  float sf, sb;    // s / z there
  float kf, kb;    // k / z there
  float uf, ub;    // sun / z there
};
enum AttrMember { kQf, kQb, kSf, kSb, kKf, kKb, kUf, kUb };  // Attr's members in order

// A point's depth and attributes on the way to the screen.
struct Point {
  float z, s, k, sun;
};
Point point(float z, const TetVertex& v) { return Point{z, v.s, v.k, v.sun}; }

// The attributes of a front point and a back point.
Attr attr(const Point& f, const Point& b) {
  return Attr{1.0f / f.z, 1.0f / b.z, f.s / f.z, b.s / b.z, f.k / f.z, b.k / b.z, f.sun / f.z, b.sun / b.z};
}

// A point's attributes over its depth (1/z, s/z, k/z, sun/z): a silhouette
// vertex's front and back points are the same point, so its Attr holds
// each of these twice.
struct Silhouette {
  float q, s, k, u;
};

// One tetrahedron's projection as the raster reads it (Shirley-Tuchman):
// its 3 or 4 triangles fan around the apex, the projection of the thick
// vertex, and share its attributes; triangle e joins the apex to the ring's
// vertices e and e + 1 (mod count). Kept once per tetrahedron, so a frame
// stores and reads about a third of what its triangles would take; the
// raster puts each triangle together from the same floats (the same bits).
struct Split {
  vec2 apex;
  Attr thick;
  vec2 p[4];  // the projected vertices
  Silhouette silhouette[4];
  uint8_t ring[4];
  uint8_t count = 0;      // triangles: 3 (class 1), 4 (class 2), 0 (nothing to draw)
  bool sampleSun = false;  // its vertices disagree on the sun: ask along each fragment
  // Triangle e's vertices and their attributes, each an Attr as 8 lanes
  // (kQf ... kUb).
  void triangle(int e, vec2 (&P)[3], __m256 (&V)[3]) const {
    static_assert(sizeof(Attr) == 8 * sizeof(float) && sizeof(Silhouette) == 4 * sizeof(float));
    const int a = ring[e], b = ring[e + 1 == count ? 0 : e + 1];
    P[0] = apex, P[1] = p[a], P[2] = p[b];
    const __m256i twice = _mm256_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3);  // q s k u -> q q s s k k u u
    V[0] = _mm256_loadu_ps(&thick.qf);
    V[1] = _mm256_permutevar8x32_ps(_mm256_castps128_ps256(_mm_loadu_ps(&silhouette[a].q)), twice);
    V[2] = _mm256_permutevar8x32_ps(_mm256_castps128_ps256(_mm_loadu_ps(&silhouette[b].q)), twice);
  }
  // The box of its triangles' vertices.
  void bounds(float& x0, float& x1, float& y0, float& y1) const {
    x0 = x1 = apex.x;
    y0 = y1 = apex.y;
    for (int e = 0; e < count; ++e) {
      const vec2& v = p[ring[e]];
      x0 = std::min(x0, v.x), x1 = std::max(x1, v.x);
      y0 = std::min(y0, v.y), y1 = std::max(y1, v.y);
    }
  }
};

// The screen tiles (kTile pixels a side) a box overlaps: false for a box
// off the screen.
struct TileRange {
  int tx0, tx1, ty0, ty1;
};
bool tilesOf(float x0, float x1, float y0, float y1, int width, int height, int tile, int tilesX, int tilesY,
             TileRange& out) {
  if (x1 < 0.0f || y1 < 0.0f || x0 >= float(width) || y0 >= float(height)) return false;
  out.tx0 = std::max(0, int(x0) / tile), out.tx1 = std::min(tilesX - 1, int(x1) / tile);
  out.ty0 = std::max(0, int(y0) / tile), out.ty1 = std::min(tilesY - 1, int(y1) / tile);
  return true;
}

float cross2(const vec2& a, const vec2& b) { return a.x * b.y - a.y * b.x; }

struct Projector {
  const CameraView& view;
  vec3 eye, forward, right, up;
  float sx, sy;  // pixels per unit of tan
  explicit Projector(const CameraView& v) : view(v) {
    eye = v.position;
    forward = v.forward();
    right = v.right();
    up = v.up();
    const float tanHalf = std::tan(0.5f * v.verticalFovRadians);
    sy = 0.5f * float(v.height) / tanHalf;
    sx = sy;  // square pixels
  }
  vec2 project(const vec3& p) const {
    const vec3 d = p - eye;
    const float z = glm::dot(d, forward);
    return vec2(0.5f * float(view.width) + sx * glm::dot(d, right) / z, 0.5f * float(view.height) - sy * glm::dot(d, up) / z);
  }
  float depth(const vec3& p) const { return glm::dot(p - eye, forward); }
  vec3 rayThrough(const vec2& px) const {
    const float x = (px.x - 0.5f * float(view.width)) / sx, y = (0.5f * float(view.height) - px.y) / sy;
    return glm::normalize(forward + x * right + y * up);
  }
};

// Closest point on segment ab to the line eye + t r: its distance along r.
bool pointOnEdgeAlongRay(const vec3& eye, const vec3& r, const TetVertex& a, const TetVertex& b, float& t, Point& q) {
  const vec3 u = b.position - a.position, w0 = a.position - eye;
  const float aa = glm::dot(r, r), bb = glm::dot(r, u), cc = glm::dot(u, u), dd = glm::dot(r, w0), ee = glm::dot(u, w0);
  const float den = aa * cc - bb * bb;
  if (std::abs(den) < 1e-20f) return false;
  const float v = std::clamp((bb * dd - aa * ee) / den, 0.0f, 1.0f);  // along the edge
  const vec3 p = a.position + v * u;
  t = glm::dot(p - eye, r);
  q = Point{0.0f, a.s + v * (b.s - a.s), a.k + v * (b.k - a.k), a.sun + v * (b.sun - a.sun)};
  return true;
}

// Splits one tetrahedron's projection into triangles (Shirley-Tuchman):
// out.count of them, 0 for a degenerate projection.
void splitProjection(const Projector& pr, const Tetrahedron& tet, Split& out) {
  vec2* const P = out.p;
  for (int i = 0; i < 4; ++i) {
    P[i] = pr.project(tet.v[i].position);
    const Point q = point(pr.depth(tet.v[i].position), tet.v[i]);
    const Attr a = attr(q, q);
    out.silhouette[i] = Silhouette{a.qf, a.sf, a.kf, a.uf};
  }
  out.count = 0;
  // Class 1: a vertex projects inside the triangle of the other three.
  for (int i = 0; i < 4; ++i) {
    const int j = (i + 1) % 4, k = (i + 2) % 4, l = (i + 3) % 4;
    const float area = cross2(P[k] - P[j], P[l] - P[j]);
    if (std::abs(area) < 1e-12f) continue;
    const float w0 = cross2(P[k] - P[i], P[l] - P[i]) / area, w1 = cross2(P[l] - P[i], P[j] - P[i]) / area;
    const float w2 = 1.0f - w0 - w1;
    if (w0 < 0.0f || w1 < 0.0f || w2 < 0.0f) continue;
    // The eye ray through vertex i meets the opposite face at Q.
    const vec3 r = glm::normalize(tet.v[i].position - pr.eye);
    const vec3 A = tet.v[j].position, B = tet.v[k].position, C = tet.v[l].position;
    const vec3 n = glm::cross(B - A, C - A);
    const float rn = glm::dot(r, n);
    if (std::abs(rn) < 1e-30f) continue;
    const float tq = glm::dot(A - pr.eye, n) / rn;
    const vec3 Q = pr.eye + tq * r;
    const float nn = glm::dot(n, n);
    const float bA = glm::dot(glm::cross(B - Q, C - Q), n) / nn, bB = glm::dot(glm::cross(C - Q, A - Q), n) / nn;
    const float bC = 1.0f - bA - bB;
    const Point pq{pr.depth(Q), bA * tet.v[j].s + bB * tet.v[k].s + bC * tet.v[l].s,
                   bA * tet.v[j].k + bB * tet.v[k].k + bC * tet.v[l].k,
                   bA * tet.v[j].sun + bB * tet.v[k].sun + bC * tet.v[l].sun};
    const Point pi = point(pr.depth(tet.v[i].position), tet.v[i]);
    out.thick = pi.z <= pq.z ? attr(pi, pq) : attr(pq, pi);
    out.apex = P[i];
    out.ring[0] = uint8_t(j), out.ring[1] = uint8_t(k), out.ring[2] = uint8_t(l);
    out.count = 3;
    return;
  }
  // Class 2: two opposite edges cross in the projection.
  const int pairs[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
  for (const auto& q : pairs) {
    const vec2 a = P[q[0]], b = P[q[1]], c = P[q[2]], d = P[q[3]];
    const float den = cross2(b - a, d - c);
    if (std::abs(den) < 1e-12f) continue;
    const float u = cross2(c - a, d - c) / den, v = cross2(c - a, b - a) / den;
    if (u < 0.0f || u > 1.0f || v < 0.0f || v > 1.0f) continue;
    const vec2 X = a + u * (b - a);
    const vec3 r = pr.rayThrough(X);
    float t1, t2;
    Point e1, e2;
    if (!pointOnEdgeAlongRay(pr.eye, r, tet.v[q[0]], tet.v[q[1]], t1, e1) ||
        !pointOnEdgeAlongRay(pr.eye, r, tet.v[q[2]], tet.v[q[3]], t2, e2))
      continue;
    // Depths along the view axis of the two closest points (t * cos of the ray's angle).
    const float cosR = glm::dot(r, pr.forward);
    e1.z = t1 * cosR;
    e2.z = t2 * cosR;
    out.thick = e1.z <= e2.z ? attr(e1, e2) : attr(e2, e1);
    // The quadrilateral a c b d around X.
    out.apex = X;
    out.ring[0] = uint8_t(q[0]), out.ring[1] = uint8_t(q[2]), out.ring[2] = uint8_t(q[1]), out.ring[3] = uint8_t(q[3]);
    out.count = 4;
    return;
  }
  // A degenerate projection (flat tetrahedron seen edge-on): nothing to draw (count 0).
}

}  // namespace

struct ProjectionScratch::Impl {
  // The tetrahedra in runs of kChunk, set up and binned in parallel: each
  // run's splits in order (a tetrahedron or a near-plane piece each), and
  // per screen tile the indices of those whose triangles' box overlaps it.
  // Runs in order, then each run's order, then each split's triangles in
  // order, is the global order.
  static constexpr size_t kChunk = 2048;
  struct Chunk {
    std::vector<Split> splits;
    std::vector<std::vector<uint32_t>> bins;
    std::vector<Tetrahedron> pieces;
    size_t tetrahedra = 0, clipped = 0, triangles = 0;
  };
  std::vector<Chunk> chunks;
  std::vector<float> pixelScale;  // per pixel: distance along its ray per unit of depth
  // Reduced resolution: the coarse pixels' surfaces as view depths and as
  // distances along their rays.
  std::vector<float> coarseZ, coarseDepth;
  bool skipOccludedTriangles = true;
};
ProjectionScratch::ProjectionScratch() : impl(std::make_unique<Impl>()) {}
ProjectionScratch::~ProjectionScratch() = default;
void ProjectionScratch::setSkipOccludedTriangles(bool on) { impl->skipOccludedTriangles = on; }

namespace {

ProjectionStats project(const CameraView& view, std::span<const Tetrahedron> tets, const PreintegrationTable3D& table,
                        const float* surfaceDepth, ProjectionBuffer& out, float terminationTransmittance,
                        ProjectionScratch* scratch, ProjectionBlend blend, const ProjectionLight* light,
                        bool recordEnds) {
  const bool emissive = blend == ProjectionBlend::Emissive;
  if (emissive) terminationTransmittance = 0.0f;
  ProjectionScratch ownScratch;
  ProjectionScratch::Impl& store = *(scratch ? scratch : &ownScratch)->impl;
  ProjectionStats stats;
  const auto start = std::chrono::steady_clock::now();
  out.reset(view.width, view.height);
  const bool ends = recordEnds && !emissive;
  if (ends) {
    out.endSigma.assign(out.color.size(), 0.0f);
    out.endColor.assign(out.color.size(), vec3(0.0f));
  }
  const Projector pr(view);
  // Volumetric near-plane clipping (004 Sec. 4.3), then the triangles, in order.
  const float nearDistance = view.nearPlane * 1.0001f;
  const float planeD = glm::dot(pr.forward, pr.eye) + nearDistance;
  constexpr int kTile = 32;
  const int tilesX = (view.width + kTile - 1) / kTile, tilesY = (view.height + kTile - 1) / kTile;
  const size_t kChunk = ProjectionScratch::Impl::kChunk;
  store.chunks.resize((tets.size() + kChunk - 1) / kChunk);
  parallelFor(0, int(store.chunks.size()), 1, [&](IndexRange range) {
    for (int c = range.begin(); c != range.end(); ++c) {
      ProjectionScratch::Impl::Chunk& chunk = store.chunks[size_t(c)];
      std::vector<Split>& splits = chunk.splits;
      splits.clear();
      chunk.tetrahedra = chunk.clipped = chunk.triangles = 0;
      chunk.bins.resize(size_t(tilesX) * size_t(tilesY));
      for (auto& bin : chunk.bins) bin.clear();
      // A tetrahedron (or a piece of one) split, and binned into the screen
      // tiles its triangles' box overlaps, in order: each tile gets the union
      // of the tiles its triangles would get alone.
      auto add = [&](const Tetrahedron& p) {
        ++chunk.tetrahedra;
        Split& split = splits.emplace_back();
        splitProjection(pr, p, split);
        chunk.triangles += split.count;
        if (split.count == 0) {  // a degenerate projection
          splits.pop_back();
          return;
        }
        float x0, x1, y0, y1;
        split.bounds(x0, x1, y0, y1);
        TileRange r;
        if (!tilesOf(x0, x1, y0, y1, view.width, view.height, kTile, tilesX, tilesY, r)) {
          splits.pop_back();  // off the screen
          return;
        }
        // Where the vertices' sunlight differs, a shadow edge crosses the
        // tetrahedron: with a sampler at hand, its fragments ask for it.
        if (light && light->sun && light->edgesOnly) {
          float lo = p.v[0].sun, hi = p.v[0].sun;
          for (const TetVertex& v : p.v) {
            lo = std::min(lo, v.sun);
            hi = std::max(hi, v.sun);
          }
          split.sampleSun = hi - lo > light->edgeThreshold;
        }
        const uint32_t index = uint32_t(splits.size() - 1);
        for (int ty = r.ty0; ty <= r.ty1; ++ty)
          for (int tx = r.tx0; tx <= r.tx1; ++tx) chunk.bins[size_t(ty) * size_t(tilesX) + size_t(tx)].push_back(index);
      };
      const size_t first = size_t(c) * kChunk, last = std::min(tets.size(), first + kChunk);
      for (size_t k = first; k != last; ++k) {
        const Tetrahedron& t = tets[k];
        bool crosses = false;
        for (const TetVertex& v : t.v) crosses = crosses || glm::dot(pr.forward, v.position) < planeD;
        if (!crosses) {
          add(t);
          continue;
        }
        std::vector<Tetrahedron>& pieces = chunk.pieces;
        pieces.clear();
        clipTetrahedron(t, pr.forward, planeD, pieces);
        chunk.clipped += pieces.empty() ? 0 : pieces.size() - 1;
        // Front to back among the pieces (they are convex and disjoint).
        std::sort(pieces.begin(), pieces.end(), [&](const Tetrahedron& a, const Tetrahedron& b) {
          auto centre = [&](const Tetrahedron& x) {
            return glm::length(0.25f * (x.v[0].position + x.v[1].position + x.v[2].position + x.v[3].position) -
                               pr.eye);
          };
          return centre(a) < centre(b);
        });
        for (const Tetrahedron& p : pieces) add(p);
      }
    }
  });
  for (const ProjectionScratch::Impl::Chunk& chunk : store.chunks) {
    stats.tetrahedra += chunk.tetrahedra;
    stats.clipped += chunk.clipped;
    stats.triangles += chunk.triangles;
  }

  // Each pixel's distance along its ray per unit of view depth, once a frame
  // (the fragments' expression, so the same bits).
  std::vector<float>& pixelScale = store.pixelScale;
  pixelScale.resize(size_t(view.width) * size_t(view.height));
  parallelFor(0, view.height, 16, [&](IndexRange rows) {
    for (int y = rows.begin(); y != rows.end(); ++y) {
      const float ry = (0.5f * float(view.height) - (float(y) + view.subpixel.y)) / pr.sy;
      for (int x = 0; x < view.width; ++x) {
        const float rx = (float(x) + view.subpixel.x - 0.5f * float(view.width)) / pr.sx;
        pixelScale[size_t(y) * size_t(view.width) + size_t(x)] = std::sqrt(1.0f + rx * rx + ry * ry);
      }
    }
  });
  const auto binned = std::chrono::steady_clock::now();
  std::atomic<uint64_t> fragments{0}, terminated{0}, sunSampled{0}, occludedTriangles{0};
  const bool skipOpaque = store.skipOccludedTriangles && !emissive && terminationTransmittance > 0.0f;
  const float cut = terminationTransmittance;
  parallelFor(0, tilesX * tilesY, 1, [&](IndexRange range) {
    uint64_t local = 0, skipped = 0, asked = 0, opaqueTriangles = 0;
    // The buffers as plain pointers: the fragments' stores would otherwise
    // make the compiler reload the vectors' data pointers after each one.
    vec3* const color = out.color.data();
    float* const opticalDepth = out.opticalDepth.data();
    float* const transmittance = out.transmittance.data();
    float* const tNear = out.tNear.data();
    float* const tFar = out.tFar.data();
    float* const endSigma = ends ? out.endSigma.data() : nullptr;
    vec3* const endColor = ends ? out.endColor.data() : nullptr;
    for (int tile = range.begin(); tile != range.end(); ++tile) {
      const int tx = tile % tilesX, ty = tile / tilesX;
      const int px0 = tx * kTile, py0 = ty * kTile;
      const int px1 = std::min(view.width, px0 + kTile), py1 = std::min(view.height, py0 + kTile);
      int open = (px1 - px0) * (py1 - py0);  // pixels still taking fragments
      // Per row of the tile, the pixels already opaque (bit x - px0): a
      // triangle whose box holds only such pixels draws nothing.
      static_assert(kTile == 32);
      uint32_t opaqueRows[kTile] = {};
      for (const ProjectionScratch::Impl::Chunk& chunk : store.chunks) {
        if (open == 0) break;  // the whole tile is opaque
        for (uint32_t index : chunk.bins[size_t(tile)]) {
          if (open == 0) break;
          const Split& split = chunk.splits[index];
          for (int part = 0; part < split.count; ++part) {
            if (open == 0) break;
            // The triangle: the apex and the ring's vertices part and
            // part + 1, with their attributes as vectors of Attr's members.
            vec2 P[3];
            __m256 V[3];
            split.triangle(part, P, V);
            {
              // Only the triangles whose own box overlaps this tile, as when
              // each triangle was binned alone.
              TileRange r;
              if (!tilesOf(std::min({P[0].x, P[1].x, P[2].x}), std::max({P[0].x, P[1].x, P[2].x}),
                           std::min({P[0].y, P[1].y, P[2].y}), std::max({P[0].y, P[1].y, P[2].y}), view.width,
                           view.height, kTile, tilesX, tilesY, r) ||
                  tx < r.tx0 || tx > r.tx1 || ty < r.ty0 || ty > r.ty1)
                continue;
            }
            float area = cross2(P[1] - P[0], P[2] - P[0]);
            if (std::abs(area) < 1e-12f) continue;
            if (area < 0.0f) {  // counter-clockwise in pixel coordinates
              std::swap(P[1], P[2]);
              std::swap(V[1], V[2]);
              area = -area;
            }
            const int y0 = std::max(py0, int(std::floor(std::min({P[0].y, P[1].y, P[2].y}))));
            const int y1 = std::min(py1 - 1, int(std::ceil(std::max({P[0].y, P[1].y, P[2].y}))));
            if (skipOpaque && y0 <= y1) {
              // The columns any of its fragments may take (the row spans below
              // reach one pixel past the box), clamped to the tile.
              const int x0 = std::max(px0, int(std::floor(std::min({P[0].x, P[1].x, P[2].x}))) - 1);
              const int x1 = std::min(px1 - 1, int(std::ceil(std::max({P[0].x, P[1].x, P[2].x}))) + 1);
              if (x0 <= x1) {
                const uint32_t columns = uint32_t((uint64_t(2) << (x1 - px0)) - (uint64_t(1) << (x0 - px0)));
                bool covered = true;
                for (int y = y0; y <= y1 && covered; ++y) covered = (opaqueRows[y - py0] & columns) == columns;
                if (covered) {
                  ++opaqueTriangles;
                  continue;
                }
              }
            }
            // Top-left fill rule: a pixel centre on an edge belongs to one triangle only.
            auto owns = [](const vec2& a, const vec2& b) {
              const vec2 e = b - a;
              return (e.y == 0.0f && e.x > 0.0f) || e.y < 0.0f;
            };
            const bool own[3] = {owns(P[1], P[2]), owns(P[2], P[0]), owns(P[0], P[1])};
            // Edge functions e_i(x, y) = A_i x + B_i y + C_i at pixel centres.
            // Each edge is evaluated in one canonical direction and negated for
            // the other, so two triangles sharing it see exactly opposite values.
            float A[3], B[3], C[3];
            auto edge = [](vec2 a, vec2 b, float& ea, float& eb, float& ec) {
              const bool flip = a.x > b.x || (a.x == b.x && a.y > b.y);
              if (flip) std::swap(a, b);
              ea = -(b.y - a.y);
              eb = b.x - a.x;
              ec = -(ea * a.x + eb * a.y);
              if (flip) {
                ea = -ea;
                eb = -eb;
                ec = -ec;
              }
            };
            edge(P[1], P[2], A[0], B[0], C[0]);
            edge(P[2], P[0], A[1], B[1], C[1]);
            edge(P[0], P[1], A[2], B[2], C[2]);
            // Attributes as planes a + bx x + by y over the pixel plane, all 8
            // of Attr's at once (lane by lane the scalar expression):
            // v = w0 v0 + w1 v1 + (1 - w0 - w1) v2 with w_i = e_i / area.
            const float invArea = 1.0f / area;
            alignas(32) float P0[8], P1[8], P2[8];  // per Attr member (kQf ...): a, bx, by
            {
              const __m256 v0 = V[0], v1 = V[1], v2 = V[2];
              const __m256 d0 = _mm256_sub_ps(v0, v2), d1 = _mm256_sub_ps(v1, v2), inv = _mm256_set1_ps(invArea);
              auto coefficient = [&](const float E[3]) {
                return _mm256_mul_ps(
                    _mm256_add_ps(_mm256_mul_ps(d0, _mm256_set1_ps(E[0])), _mm256_mul_ps(d1, _mm256_set1_ps(E[1]))),
                    inv);
              };
              _mm256_store_ps(P0, _mm256_add_ps(coefficient(C), v2));
              _mm256_store_ps(P1, coefficient(A));
              _mm256_store_ps(P2, coefficient(B));
            }
            const bool vertexSun = light && (!light->sun || (light->edgesOnly && !split.sampleSun));
            // The rows' spans divide by the edges' A (any rounding is inside
            // the span's one-pixel margin: the exact test decides).
            float invA[3];
            for (int i = 0; i < 3; ++i) invA[i] = A[i] != 0.0f ? 1.0f / A[i] : 0.0f;
            for (int y = y0; y <= y1; ++y) {
              const float cy = float(y) + view.subpixel.y;
              const float ry = (0.5f * float(view.height) - cy) / pr.sy;  // the pixel ray's tan in y
              // The row's span from the three edges (then the exact test at its ends).
              float lo = float(px0), hi = float(px1 - 1);
              bool empty = false;
              for (int i = 0; i < 3; ++i) {
                const float r = B[i] * cy + C[i];
                if (A[i] > 0.0f)
                  lo = std::max(lo, -r * invA[i] - view.subpixel.x);
                else if (A[i] < 0.0f)
                  hi = std::min(hi, -r * invA[i] - view.subpixel.x);
                else if (r < 0.0f)
                  empty = true;
              }
              if (empty || hi < lo - 1.0f) continue;
              const int xa = std::max(px0, int(std::floor(lo)) - 1), xb = std::min(px1 - 1, int(std::ceil(hi)) + 1);
              // 8 pixels at a time: the edge tests, the depths and the
              // attributes are the scalar expressions, lane by lane (the build
              // does not contract a * b + c), so every fragment keeps its bits.
              const size_t rowBase = size_t(y) * size_t(view.width);
              const __m256 vcy = _mm256_set1_ps(cy);
              auto planeAt = [&](int m, __m256 cx) {  // P0 + P1 cx + P2 cy, left to right
                return _mm256_add_ps(_mm256_add_ps(_mm256_set1_ps(P0[m]), _mm256_mul_ps(_mm256_set1_ps(P1[m]), cx)),
                                     _mm256_mul_ps(_mm256_set1_ps(P2[m]), vcy));
              };
              for (int x = xa; x <= xb; x += 8) {
                const __m256i laneIndex = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                const __m256i live = _mm256_cmpgt_epi32(_mm256_set1_epi32(xb - x + 1), laneIndex);
                const __m256 cx = _mm256_add_ps(_mm256_cvtepi32_ps(_mm256_add_epi32(_mm256_set1_epi32(x), laneIndex)),
                                                _mm256_set1_ps(view.subpixel.x));
                __m256 go = _mm256_castsi256_ps(live);
                for (int i = 0; i < 3; ++i) {
                  const __m256 e = _mm256_add_ps(
                      _mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(A[i]), cx), _mm256_mul_ps(_mm256_set1_ps(B[i]), vcy)),
                      _mm256_set1_ps(C[i]));
                  go = _mm256_and_ps(go, _mm256_cmp_ps(e, _mm256_setzero_ps(), _CMP_NLT_UQ));  // not e < 0
                  if (!own[i]) go = _mm256_and_ps(go, _mm256_cmp_ps(e, _mm256_setzero_ps(), _CMP_NEQ_UQ));
                }
                if (_mm256_testz_ps(go, go)) continue;
                const float* Trow = transmittance + rowBase + size_t(x);
                const __m256 T8 = _mm256_maskload_ps(Trow, live);
                const __m256 opaque = _mm256_cmp_ps(T8, _mm256_set1_ps(cut), _CMP_LT_OQ);
                skipped += uint64_t(__builtin_popcount(unsigned(_mm256_movemask_ps(_mm256_and_ps(go, opaque)))));
                go = _mm256_andnot_ps(opaque, go);
                const __m256 qf = planeAt(kQf, cx), qb = planeAt(kQb, cx);
                go = _mm256_and_ps(go, _mm256_and_ps(_mm256_cmp_ps(qf, _mm256_setzero_ps(), _CMP_GT_OQ),
                                                     _mm256_cmp_ps(qb, _mm256_setzero_ps(), _CMP_GT_OQ)));
                const __m256 one = _mm256_set1_ps(1.0f);
                const __m256 zf = _mm256_div_ps(one, qf), zb = _mm256_div_ps(one, qb);
                const __m256 scale = _mm256_maskload_ps(pixelScale.data() + rowBase + size_t(x), live);
                __m256 l = _mm256_mul_ps(_mm256_sub_ps(zb, zf), scale);
                go = _mm256_and_ps(go, _mm256_cmp_ps(l, _mm256_setzero_ps(), _CMP_GT_OQ));
                const __m256 front = _mm256_mul_ps(zf, scale);  // distance to the front point
                const __m256 sf = _mm256_mul_ps(planeAt(kSf, cx), zf), kf = _mm256_mul_ps(planeAt(kKf, cx), zf);
                __m256 sb = _mm256_mul_ps(planeAt(kSb, cx), zb), kb = _mm256_mul_ps(planeAt(kKb, cx), zb);
                __m256 uf = one, ub = one;
                if (vertexSun) {
                  uf = _mm256_mul_ps(planeAt(kUf, cx), zf);
                  ub = _mm256_mul_ps(planeAt(kUb, cx), zb);
                }
                if (surfaceDepth) {
                  const __m256 ts = _mm256_maskload_ps(surfaceDepth + rowBase + size_t(x), live);
                  go = _mm256_and_ps(go, _mm256_cmp_ps(front, ts, _CMP_NGE_UQ));  // behind the opaque surface: out
                  // Reaching it: the segment shortened there.
                  const __m256 reach = _mm256_cmp_ps(_mm256_add_ps(front, l), ts, _CMP_GT_OQ);
                  const __m256 keep = _mm256_div_ps(_mm256_sub_ps(ts, front), l);
                  sb = _mm256_blendv_ps(sb, _mm256_add_ps(sf, _mm256_mul_ps(keep, _mm256_sub_ps(sb, sf))), reach);
                  kb = _mm256_blendv_ps(kb, _mm256_add_ps(kf, _mm256_mul_ps(keep, _mm256_sub_ps(kb, kf))), reach);
                  ub = _mm256_blendv_ps(ub, _mm256_add_ps(uf, _mm256_mul_ps(keep, _mm256_sub_ps(ub, uf))), reach);
                  l = _mm256_blendv_ps(l, _mm256_sub_ps(ts, front), reach);
                }
                const unsigned lanes = unsigned(_mm256_movemask_ps(go));
                if (lanes == 0) continue;
                // The table's length: l max(0, (kf + kb) / 2), as std::max(0, v) is written.
                const __m256 k = _mm256_mul_ps(_mm256_set1_ps(0.5f), _mm256_add_ps(kf, kb));
                const __m256 tableLength = _mm256_mul_ps(l, _mm256_max_ps(k, _mm256_setzero_ps()));
                __m256 tau, pr8, pg8, pb8;  // optical depth, colour per unit opacity
                table.lookupPerOpacity8(sf, sb, tableLength, lanes, tau, pr8, pg8, pb8);
                const __m256 zero = _mm256_setzero_ps();
                const __m256 absorbs = _mm256_and_ps(go, _mm256_cmp_ps(tau, zero, _CMP_GT_OQ));
                const unsigned absorbing = unsigned(_mm256_movemask_ps(absorbs));
                if (light && absorbing != 0) {
                  __m256 seen;
                  if (vertexSun) {  // std::clamp(0.5 (uf + ub), 0, 1)
                    seen = simd::clampLikeStd(_mm256_mul_ps(_mm256_set1_ps(0.5f), _mm256_add_ps(uf, ub)), zero, one);
                  } else {
                    alignas(32) float frontOf[8], lengthOf[8], seenOf[8] = {}, dx[8] = {}, dy[8] = {}, dz[8] = {};
                    _mm256_store_ps(frontOf, front);
                    _mm256_store_ps(lengthOf, l);
                    for (unsigned m = absorbing; m != 0; m &= m - 1) {
                      const int lane = __builtin_ctz(m);
                      const float rx = (float(x + lane) + view.subpixel.x - 0.5f * float(view.width)) / pr.sx;
                      const vec3 dir =
                          (pr.forward + rx * pr.right + ry * pr.up) * (1.0f / pixelScale[rowBase + size_t(x + lane)]);
                      dx[lane] = dir.x, dy[lane] = dir.y, dz[lane] = dir.z;
                      ++asked;
                    }
                    light->meanVisibility8(pr.eye, dx, dy, dz, frontOf, lengthOf, absorbing, seenOf);
                    seen = _mm256_load_ps(seenOf);
                  }
                  // perOpacity *= constant + perSun seen, where tau > 0.
                  auto lit = [&](__m256 c, float constant, float perSun) {
                    const __m256 f =
                        _mm256_add_ps(_mm256_set1_ps(constant), _mm256_mul_ps(_mm256_set1_ps(perSun), seen));
                    return _mm256_blendv_ps(c, _mm256_mul_ps(c, f), absorbs);
                  };
                  pr8 = lit(pr8, light->constant.x, light->perSun.x);
                  pg8 = lit(pg8, light->constant.y, light->perSun.y);
                  pb8 = lit(pb8, light->constant.z, light->perSun.z);
                }
                const __m256i goMask = _mm256_castps_si256(go), absorbsMask = _mm256_castps_si256(absorbs);
                float* const od = opticalDepth + rowBase + size_t(x);
                float* const nearRow = tNear + rowBase + size_t(x);
                float* const farRow = tFar + rowBase + size_t(x);
                // The range of what absorbs: std::min(near, front), std::max(far, front + l) as they are written.
                auto widenRange = [&]() {
                  const __m256 n0 = _mm256_maskload_ps(nearRow, absorbsMask),
                               f0 = _mm256_maskload_ps(farRow, absorbsMask);
                  const __m256 back = _mm256_add_ps(front, l);
                  _mm256_maskstore_ps(nearRow, absorbsMask,
                                      _mm256_blendv_ps(n0, front, _mm256_cmp_ps(front, n0, _CMP_LT_OQ)));
                  _mm256_maskstore_ps(farRow, absorbsMask,
                                      _mm256_blendv_ps(f0, back, _mm256_cmp_ps(f0, back, _CMP_LT_OQ)));
                };
                // The lanes' colours into the pixels' (r, g, b) triples (vec3 +=,
                // or = with `add` false).
                auto toPixels = [&](vec3* to, unsigned which, __m256 r, __m256 g, __m256 b, bool add) {
                  alignas(32) float rOf[8], gOf[8], bOf[8];
                  _mm256_store_ps(rOf, r);
                  _mm256_store_ps(gOf, g);
                  _mm256_store_ps(bOf, b);
                  for (unsigned m = which; m != 0; m &= m - 1) {
                    const int lane = __builtin_ctz(m);
                    vec3& pixel = to[rowBase + size_t(x + lane)];
                    pixel = add ? pixel + vec3(rOf[lane], gOf[lane], bOf[lane]) : vec3(rOf[lane], gOf[lane], bOf[lane]);
                  }
                };
                if (emissive) {
                  // Optical depth and depth-weighted colour: sums, so the order does not matter.
                  toPixels(color, absorbing, _mm256_mul_ps(pr8, tau), _mm256_mul_ps(pg8, tau), _mm256_mul_ps(pb8, tau),
                           true);
                  _mm256_maskstore_ps(od, absorbsMask, _mm256_add_ps(_mm256_maskload_ps(od, absorbsMask), tau));
                  widenRange();
                  local += uint64_t(__builtin_popcount(lanes));
                  continue;
                }
                // The farthest stretch so far (front to back), for upsampling.
                if (ends && absorbing != 0) {
                  _mm256_maskstore_ps(endSigma + rowBase + size_t(x), absorbsMask, _mm256_div_ps(tau, l));
                  toPixels(endColor, absorbing, pr8, pg8, pb8, false);
                }
                // Front to back: the new fragment is behind what is there. One
                // exp serves the opacity and the transmittance (std::exp's bits).
                const __m256 e = simd::expExact8(_mm256_xor_ps(tau, _mm256_set1_ps(-0.0f)));
                const __m256 opacity =
                    _mm256_blendv_ps(_mm256_sub_ps(one, e),
                                     _mm256_mul_ps(tau, _mm256_sub_ps(one, _mm256_mul_ps(_mm256_set1_ps(0.5f), tau))),
                                     _mm256_cmp_ps(tau, _mm256_set1_ps(1e-3f), _CMP_LT_OQ));
                const __m256 weight = _mm256_mul_ps(T8, opacity);  // T opacity perOpacity, left to right
                toPixels(color, lanes, _mm256_mul_ps(weight, pr8), _mm256_mul_ps(weight, pg8),
                         _mm256_mul_ps(weight, pb8), true);
                _mm256_maskstore_ps(od, goMask, _mm256_add_ps(_mm256_maskload_ps(od, goMask), tau));
                const __m256 Tn = _mm256_mul_ps(T8, e);
                _mm256_maskstore_ps(transmittance + rowBase + size_t(x), goMask, Tn);
                const unsigned nowOpaque =
                    unsigned(_mm256_movemask_ps(_mm256_and_ps(go, _mm256_cmp_ps(Tn, _mm256_set1_ps(cut), _CMP_LT_OQ))));
                open -= __builtin_popcount(nowOpaque);
                opaqueRows[y - py0] |= uint32_t(uint64_t(nowOpaque) << (x - px0));
                if (absorbing != 0) widenRange();
                local += uint64_t(__builtin_popcount(lanes));
              }
            }
          }
        }
      }
    }
    fragments += local;
    terminated += skipped;
    sunSampled += asked;
    occludedTriangles += opaqueTriangles;
  });
  if (emissive) {
    for (size_t i = 0; i < out.color.size(); ++i) {
      const float tau = out.opticalDepth[i];
      if (!(tau > 0.0f)) continue;
      out.color[i] *= -std::expm1(-tau) / tau;
      out.transmittance[i] = std::exp(-tau);
    }
  }
  stats.fragments = fragments;
  stats.terminated = terminated;
  stats.sunSampled = sunSampled;
  stats.occludedTriangles = occludedTriangles;
  const auto end = std::chrono::steady_clock::now();
  stats.setupMilliseconds = std::chrono::duration<double, std::milli>(binned - start).count();
  stats.rasterMilliseconds = std::chrono::duration<double, std::milli>(end - binned).count();
  return stats;
}

}  // namespace

ProjectionStats projectTetrahedra(const CameraView& view, std::span<const Tetrahedron> tets,
                                  const PreintegrationTable3D& table, const float* surfaceDepth,
                                  ProjectionBuffer& out, float terminationTransmittance,
                                  ProjectionScratch* scratch, ProjectionBlend blend, const ProjectionLight* light) {
  return project(view, tets, table, surfaceDepth, out, terminationTransmittance, scratch, blend, light, false);
}

namespace {

// The coarse view of `view` for a factor (what the reduced projection draws on).
CameraView coarseView(const CameraView& view, int factor) {
  CameraView c = view;
  c.width = (view.width + factor - 1) / factor;
  c.height = (view.height + factor - 1) / factor;
  // Pixels `factor` times larger: the field of view grows with the rounding up.
  c.verticalFovRadians = 2.0f * std::atan(std::tan(0.5f * view.verticalFovRadians) * float(c.height * factor) /
                                          float(view.height));
  c.subpixel = vec2(0.5f);
  return c;
}

}  // namespace

ProjectionStats projectTetrahedra(ProjectionResolution resolution, const CameraView& view,
                                  std::span<const Tetrahedron> tets, const PreintegrationTable3D& table,
                                  const float* surfaceDepth, ProjectionBuffer& out, float terminationTransmittance,
                                  ProjectionScratch* scratch, ProjectionBlend blend, const ProjectionLight* light) {
  const int factor = int(resolution);
  if (factor <= 1)
    return projectTetrahedra(view, tets, table, surfaceDepth, out, terminationTransmittance, scratch, blend, light);
  ProjectionScratch ownScratch;
  if (!scratch) scratch = &ownScratch;
  ProjectionScratch::Impl& store = *scratch->impl;
  const auto start = std::chrono::steady_clock::now();
  const CameraView low = coarseView(view, factor);
  // Each coarse pixel's surface: where its ray meets the surfaces, from the
  // 4 full pixels around it, bilinearly where they agree (one surface) and
  // else the nearest of them (a silhouette crosses it: the full pixels of
  // the far surface will find no coarse pixel of theirs there and be
  // answered exactly). As a view depth, then as a distance along the coarse
  // pixel's ray (the fragments' expression).
  const Projector full(view), coarse(low);
  const size_t lowPixels = size_t(low.width) * size_t(low.height);
  // Without surfaces every ray is asked up to the far plane.
  store.coarseZ.assign(lowPixels, view.farPlane);
  store.coarseDepth.assign(lowPixels, kInfinity);
  if (surfaceDepth) {
    // The renderer asks a pixel's media up to its surface or the far plane
    // (Medium::segments' tMax): the depth it will compare.
    auto fullZ = [&](int x, int y) {
      x = std::clamp(x, 0, view.width - 1);
      y = std::clamp(y, 0, view.height - 1);
      const float rx = (float(x) + view.subpixel.x - 0.5f * float(view.width)) / full.sx;
      const float ry = (0.5f * float(view.height) - (float(y) + view.subpixel.y)) / full.sy;
      return std::min(surfaceDepth[size_t(y) * size_t(view.width) + size_t(x)] / std::sqrt(1.0f + rx * rx + ry * ry),
                      view.farPlane);
    };
    parallelFor(0, low.height, 4, [&](IndexRange rows) {
      for (int Y = rows.begin(); Y != rows.end(); ++Y) {
        const float ry = (0.5f * float(low.height) - (float(Y) + low.subpixel.y)) / coarse.sy;
        const float v = (float(Y) + low.subpixel.y - 0.5f * float(low.height)) * float(factor) +
                        0.5f * float(view.height) - view.subpixel.y;
        const int y0 = int(std::floor(v));
        const float fy = v - float(y0);
        for (int X = 0; X < low.width; ++X) {
          const float u = (float(X) + low.subpixel.x - 0.5f * float(low.width)) * float(factor) +
                          0.5f * float(view.width) - view.subpixel.x;
          const int x0 = int(std::floor(u));
          const float fx = u - float(x0);
          const float z00 = fullZ(x0, y0), z10 = fullZ(x0 + 1, y0), z01 = fullZ(x0, y0 + 1), z11 = fullZ(x0 + 1, y0 + 1);
          const float lo = std::min({z00, z10, z01, z11}), hi = std::max({z00, z10, z01, z11});
          // One surface: bilinear in 1 / z, exact on a plane; sky stays sky.
          float z = lo;
          if (hi - lo <= ProjectionBuffer::kUpsampleDepthTolerance * hi && lo < hi) {
            const float q = (1.0f - fy) * ((1.0f - fx) / z00 + fx / z10) + fy * ((1.0f - fx) / z01 + fx / z11);
            z = std::clamp(1.0f / q, lo, hi);
          }
          const float rx = (float(X) + low.subpixel.x - 0.5f * float(low.width)) / coarse.sx;
          const size_t i = size_t(Y) * size_t(low.width) + size_t(X);
          store.coarseZ[i] = z;
          store.coarseDepth[i] = z * std::sqrt(1.0f + rx * rx + ry * ry);
        }
      }
    });
  }
  const double depthMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ProjectionStats stats = project(low, tets, table, surfaceDepth ? store.coarseDepth.data() : nullptr, out,
                                  terminationTransmittance, scratch, blend, light, true);
  // The answers' depth range as view depths, for any full pixel's ray.
  for (size_t i = 0; i < lowPixels; ++i) {
    if (!(out.opticalDepth[i] > 0.0f)) continue;
    const float perDepth = store.pixelScale[i];
    out.tNear[i] /= perDepth;
    out.tFar[i] /= perDepth;
  }
  out.factor = factor;
  out.fullWidth = view.width;
  out.fullHeight = view.height;
  out.fullSubpixel = view.subpixel;
  out.forward = full.forward;
  out.surfaceZ.assign(store.coarseZ.begin(), store.coarseZ.end());
  if (!out.endSigma.empty()) {
    out.endTransmittance.resize(lowPixels);
    parallelFor(0, int(lowPixels), 4096, [&](IndexRange r) {
      for (int k = r.begin(); k != r.end(); ++k) {
        const size_t i = size_t(k);
        if (out.endSigma[i] > 0.0f) out.endTransmittance[i] = std::exp(-double(out.opticalDepth[i]));
      }
    });
  }
  stats.setupMilliseconds += depthMs;
  return stats;
}

}  // namespace nimbus
