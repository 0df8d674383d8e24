#include "nimbus/terrain/fog_medium.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "nimbus/engine/hash.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

// Which side of the plane through a, b, c the point p is on (sign of the volume).
double side(const vec3& a, const vec3& b, const vec3& c, const vec3& p) {
  const dvec3 A(a), B(b), C(c), P(p);
  return glm::dot(glm::cross(B - A, C - A), P - A);
}

}  // namespace

void fogPrismTetrahedra(const FogPrism& prism, const vec3& offset, float topScalar, const vec3& eyeWorld,
                        std::vector<Tetrahedron>& out, const float* sun) {
  int order[3] = {0, 1, 2};
  std::sort(order, order + 3, [&](int x, int y) { return prism.sample[x] < prism.sample[y]; });
  TetVertex bottom[3], top[3];
  for (int k = 0; k < 3; ++k) {
    const int v = order[k];
    bottom[k] = TetVertex{prism.bottom[v] + offset, 1.0f, 1.0f, sun ? sun[v] : 1.0f};
    top[k] = TetVertex{prism.bottom[v] + offset + vec3(0.0f, prism.thickness[v], 0.0f), topScalar, 1.0f,
                       sun ? sun[3 + v] : 1.0f};
  }
  const TetVertex &a = bottom[0], &b = bottom[1], &c = bottom[2], &a2 = top[0], &b2 = top[1], &c2 = top[2];
  const Tetrahedron t[3] = {{{a, b, c, c2}}, {{a, b, b2, c2}}, {{a, a2, b2, c2}}};
  bool valid[3];
  for (int k = 0; k < 3; ++k) {
    const double v = side(t[k].v[0].position, t[k].v[1].position, t[k].v[2].position, t[k].v[3].position);
    const double scale = double(glm::length(t[k].v[1].position - t[k].v[0].position)) + 1e-30;
    valid[k] = std::abs(v) > 1e-7 * scale * scale * scale;
  }
  // Shared faces: t0|t1 = (a b c'), t1|t2 = (a b' c'). ti goes before tj
  // (back to front) when the eye is on tj's side of their shared face.
  auto before = [&](const vec3& f0, const vec3& f1, const vec3& f2, const vec3& opposite_j) {
    const double sj = side(f0, f1, f2, opposite_j), se = side(f0, f1, f2, eyeWorld);
    return (sj > 0.0) == (se > 0.0);
  };
  const bool o01 = before(a.position, b.position, c2.position, b2.position);   // t1's vertex off the face: b'
  const bool o12 = before(a.position, b2.position, c2.position, a2.position);  // t2's vertex off the face: a'
  int seq[3];
  if (o01 && o12) seq[0] = 0, seq[1] = 1, seq[2] = 2;
  else if (!o01 && !o12) seq[0] = 2, seq[1] = 1, seq[2] = 0;
  else if (o01 && !o12) seq[0] = 0, seq[1] = 2, seq[2] = 1;  // t0 and t2 before t1
  else seq[0] = 1, seq[1] = 0, seq[2] = 2;                      // t1 before both
  for (int k : seq)
    if (valid[k]) out.push_back(t[k]);
}

FogMedium::FogMedium(FogFrameData data) : data_(std::move(data)) {
  storage_ = data_.storage ? data_.storage : std::make_shared<FogProjectionStorage>();
}

void FogMedium::tetrahedra(const vec3& eyeWorld, std::vector<Tetrahedron>& out) const {
  // Front to back: the prisms come back to front, and so do each one's tetrahedra.
  storage_->runs.gather(int(data_.prisms.size()), true, out, [&](int i, std::vector<Tetrahedron>& run) {
    fogPrismTetrahedra(data_.prisms[size_t(i)], data_.worldOffset, data_.topScalar, eyeWorld, run,
                       prismSun_.empty() ? nullptr : prismSun_[size_t(i)].data());
  });
}

void FogMedium::prepare(const CameraView& view, const float* surfaceDepth, const std::shared_ptr<const SunVisibility>& sun) {
  // Sunlight inside the fog, when something may stand between it and the
  // sun: colours are scaled by sky + sun x visibility (relative to
  // lightScale). Coarse: the sun at the prisms' vertices, interpolated
  // where they agree and asked along the fragments where they do not;
  // otherwise asked every half terrain sample (or map texel, if larger)
  // along each fragment, up to 4 times (the reference: all the way).
  sun_ = sun && sun->mayShadow(data_.bounds, this) ? sun : nullptr;
  prismSun_.clear();
  const bool atVertices = sun_ && sun_->mode() == LightShafts::Coarse;
  if (atVertices) {
    prismSun_.resize(data_.prisms.size());
    parallelFor(0, int(data_.prisms.size()), 256, [&](IndexRange r) {
      for (int i = r.begin(); i != r.end(); ++i) {
        const FogPrism& p = data_.prisms[size_t(i)];
        for (int v = 0; v < 3; ++v) {
          const vec3 bottom = p.bottom[v] + data_.worldOffset;
          prismSun_[size_t(i)][size_t(v)] = sun_->visibility(bottom, this);
          prismSun_[size_t(i)][size_t(3 + v)] = sun_->visibility(bottom + vec3(0.0f, p.thickness[v], 0.0f), this);
        }
      }
    });
  }
  auto share = [&](const vec3& part) {
    const vec3& all = data_.lightScale;
    return vec3(all.x > 0.0f ? part.x / all.x : 0.0f, all.y > 0.0f ? part.y / all.y : 0.0f,
                all.z > 0.0f ? part.z / all.z : 0.0f);
  };
  const float spacing = std::max(0.5f * (data_.ground ? std::min(data_.ground->spacing().x, data_.ground->spacing().y) : 1e30f), sun_ ? sun_->detail() : 0.0f);
  // Coarse: the vertices' sunlight, asked along the fragments only of
  // tetrahedra a shadow's edge crosses (their vertices disagree).
  light_ = ProjectionLight{sun_.get(), this, share(data_.skyLight), share(data_.sunLight), spacing,
                           sun_ && sun_->exact() && data_.render == FogRender::Exact ? 1 << 30 : 4, atVertices};
  if (data_.render == FogRender::Exact) return;  // answered per ray
  const auto start = std::chrono::steady_clock::now();
  std::vector<Tetrahedron>& tets = storage_->tetrahedra;
  tetrahedra(view.position, tets);
  buildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  stats_ = projectTetrahedra(data_.resolution, view, tets, *data_.table, surfaceDepth, storage_->buffer,
                             data_.render == FogRender::Projected ? data_.terminationTransmittance : 0.0f,
                             &storage_->scratch,
                             data_.render == FogRender::Emissive ? ProjectionBlend::Emissive
                                                                 : ProjectionBlend::FrontToBack,
                             sun_ ? &light_ : nullptr);
}

vec3 FogMedium::litRadiance(const vec3& tableColor, float seen) const {
  if (!sun_) return tableColor * data_.lightScale;
  return tableColor * (light_.constant + light_.perSun * seen) * data_.lightScale;
}

void FogMedium::report(Profiler& profiler) const {
  profiler.counter("fog/prisms", double(data_.prisms.size()));
  profiler.counter("fog/tetrahedra", double(stats_.tetrahedra));
  profiler.counter("fog/fragments", double(stats_.fragments));
  profiler.counter("fog/occludedTriangles", double(stats_.occludedTriangles));
  profiler.counter("fog/tetrahedraBuildMs", buildMs_);
  profiler.counter("fog/shadowedSun", sun_ ? 1.0 : 0.0);
  if (sun_) profiler.counter("fog/sunSampledFragments", double(stats_.sunSampled));
  profiler.counter("fog/projectionSetupMs", stats_.setupMilliseconds);
  profiler.counter("fog/projectionRasterMs", stats_.rasterMilliseconds);
  profiler.counter("fog/exactPrisms", double(exactPrisms_.load(std::memory_order_relaxed)));
  profiler.counter("fog/exactPrismsSkipped", double(exactPrismsSkipped_.load(std::memory_order_relaxed)));
  if (data_.resolution != ProjectionResolution::Full)
    profiler.counter("fog/upsampleMisses", double(upsampleMisses_.load(std::memory_order_relaxed)));
}

void FogMedium::segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  // The emissive model has no order to resolve: its one segment stands
  // (medium.h's homogeneous split handles any overlap).
  if (ray.primary() && (data_.render == FogRender::Emissive || (data_.render == FogRender::Projected && ray.alone))) {
    if (storage_->buffer.segment(ray, tMin, tMax, data_.lightScale, out, &data_.bounds)) return;
    // A reduced buffer saw no surface like this pixel's (a silhouette): crossed, below.
    upsampleMisses_.fetch_add(1, std::memory_order_relaxed);
    exactSegments(ray, tMin, tMax, out);
    return;
  }
  if (!ray.primary() && data_.ground && data_.thickness) {
    layerSegments(ray.ray, tMin, tMax, out);
    return;
  }
  // Overlapping pixels and exact mode: the same tetrahedra, crossed.
  if (ray.primary()) exactRays_.fetch_add(1, std::memory_order_relaxed);
  exactSegments(ray, tMin, tMax, out);
}

ShadowIdentity FogMedium::shadowIdentity() const {
  if (!data_.ground || !data_.thickness) return {};
  return ShadowIdentity{data_.thickness, Hasher()
                                             .add(data_.ground.get())
                                             .add(data_.worldOffset)
                                             .add(data_.topScalar)
                                             .add(data_.extinction)
                                             .add(data_.bottomColor)
                                             .add(data_.topColor)
                                             .add(data_.lightScale)
                                             .value |
                                             1};
}

void FogMedium::layerSegments(const Ray& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  float t0, t1;
  if (!intersectAabb(ray, data_.bounds, tMin, tMax, t0, t1) || !(t1 > t0)) return;
  const HeightField& ground = *data_.ground;
  const HeightField& thick = *data_.thickness;
  const vec2 inv = 1.0f / ground.spacing();
  const float last = float(ground.size() - 1);
  const float ds = 0.5f * std::min(ground.spacing().x, ground.spacing().y);
  const float alpha1 = float(-std::expm1(-double(data_.extinction)));  // the TF's opacity at s = 1, per metre
  const int steps = int(std::ceil((t1 - t0) / ds));
  for (int k = 0; k < steps; ++k) {
    const float a = t0 + float(k) * ds, b = std::min(t1, a + ds);
    const vec3 p = ray.origin + (0.5f * (a + b)) * ray.direction - data_.worldOffset;
    const float gi = p.x * inv.x, gj = p.z * inv.y;
    if (!(gi >= 0.0f && gi <= last && gj >= 0.0f && gj <= last)) continue;
    const float T = thick.sample(gi, gj);
    if (!(T > 0.0f)) continue;
    const float above = p.y - ground.sample(gi, gj);
    if (above < 0.0f || above > T) continue;
    // s = 1 at the ground, topScalar at the top; the TF's opacity is linear in s.
    const float sv = 1.0f + (data_.topScalar - 1.0f) * (above / T);
    const float sigma = float(-std::log1p(-double(sv * alpha1)));
    if (!(sigma > 0.0f)) continue;
    const vec3 colour = glm::mix(data_.topColor, data_.bottomColor, sv) * data_.lightScale;
    out.push_back(homogeneousSegment(a, b, sigma, sigma * colour));
  }
}

const FogMedium::Grid& FogMedium::grid() const {
  std::call_once(gridOnce_, [&] {
    Grid& g = grid_;
    const std::vector<FogPrism>& prisms = data_.prisms;
    if (prisms.empty()) return;
    vec2 lo(INFINITY), hi(-INFINITY);
    for (const FogPrism& p : prisms)
      for (const vec3& b : p.bottom) {
        lo = glm::min(lo, vec2(b.x, b.z));
        hi = glm::max(hi, vec2(b.x, b.z));
      }
    // About 2 prisms a cell.
    const float area = std::max(1e-6f, (hi.x - lo.x) * (hi.y - lo.y));
    g.cell = std::max(1e-3f, std::sqrt(2.0f * area / float(prisms.size())));
    g.origin = lo;
    g.nx = std::clamp(int(std::ceil((hi.x - lo.x) / g.cell)), 1, 4096);
    g.nz = std::clamp(int(std::ceil((hi.y - lo.y) / g.cell)), 1, 4096);
    g.cell = std::max((hi.x - lo.x) / float(g.nx), (hi.y - lo.y) / float(g.nz)) * (1.0f + 1e-6f) + 1e-6f;
    auto cellRange = [&](const FogPrism& p, int& x0, int& x1, int& z0, int& z1) {
      vec2 a(INFINITY), b(-INFINITY);
      for (const vec3& v : p.bottom) {
        a = glm::min(a, vec2(v.x, v.z));
        b = glm::max(b, vec2(v.x, v.z));
      }
      x0 = std::clamp(int((a.x - g.origin.x) / g.cell), 0, g.nx - 1);
      x1 = std::clamp(int((b.x - g.origin.x) / g.cell), 0, g.nx - 1);
      z0 = std::clamp(int((a.y - g.origin.y) / g.cell), 0, g.nz - 1);
      z1 = std::clamp(int((b.y - g.origin.y) / g.cell), 0, g.nz - 1);
    };
    g.start.assign(size_t(g.nx) * size_t(g.nz) + 1, 0);
    int x0, x1, z0, z1;
    for (const FogPrism& p : prisms) {
      cellRange(p, x0, x1, z0, z1);
      for (int z = z0; z <= z1; ++z)
        for (int x = x0; x <= x1; ++x) ++g.start[size_t(z) * size_t(g.nx) + size_t(x) + 1];
    }
    for (size_t i = 1; i < g.start.size(); ++i) g.start[i] += g.start[i - 1];
    g.prisms.resize(g.start.back());
    std::vector<uint32_t> fill(g.start.begin(), g.start.end() - 1);
    for (uint32_t i = 0; i < prisms.size(); ++i) {
      cellRange(prisms[i], x0, x1, z0, z1);
      for (int z = z0; z <= z1; ++z)
        for (int x = x0; x <= x1; ++x) g.prisms[fill[size_t(z) * size_t(g.nx) + size_t(x)]++] = i;
    }
  });
  return grid_;
}

void FogMedium::exactSegments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  float t0, t1;
  if (!intersectAabb(ray.ray, data_.bounds, tMin, tMax, t0, t1) || !(t1 > t0)) return;
  const Grid& g = grid();
  if (g.prisms.empty()) return;
  // The prisms whose cells the ray's (x, z) projection passes over in [t0, t1] (2D DDA).
  const vec3 o = ray.ray.origin - data_.worldOffset, d = ray.ray.direction;
  struct Crossing {
    TetCrossing c;
    uint32_t prism;
    int tet;
    bool edge;  // coarse sunlight: the tetrahedron's vertices disagree on the sun
  };
  thread_local std::vector<Crossing> crossings;
  thread_local std::vector<uint32_t> candidates;
  thread_local std::vector<Tetrahedron> tets;
  crossings.clear();
  candidates.clear();
  // Walk from where the ray enters the grid's rectangle.
  const Aabb gridBox{vec3(g.origin.x, data_.bounds.min.y - data_.worldOffset.y - 1.0f, g.origin.y),
                     vec3(g.origin.x + g.cell * float(g.nx), data_.bounds.max.y - data_.worldOffset.y + 1.0f,
                          g.origin.y + g.cell * float(g.nz))};
  float g0, g1;
  if (!intersectAabb(Ray{o, d}, gridBox, t0, t1, g0, g1)) return;
  const vec2 p0 = vec2(o.x, o.z) + g0 * vec2(d.x, d.z);
  int cx = std::clamp(int(std::floor((p0.x - g.origin.x) / g.cell)), 0, g.nx - 1);
  int cz = std::clamp(int(std::floor((p0.y - g.origin.y) / g.cell)), 0, g.nz - 1);
  const int sx = d.x > 0.0f ? 1 : -1, sz = d.z > 0.0f ? 1 : -1;
  auto nextBoundary = [&](int c, int s, float origin, float pos, float dir) {
    if (dir == 0.0f) return INFINITY;
    const float edge = origin + g.cell * float(s > 0 ? c + 1 : c);
    return g0 + (edge - pos) / dir;
  };
  float tx = nextBoundary(cx, sx, g.origin.x, p0.x, d.x), tz = nextBoundary(cz, sz, g.origin.y, p0.y, d.z);
  const float dtx = d.x != 0.0f ? g.cell / std::abs(d.x) : INFINITY, dtz = d.z != 0.0f ? g.cell / std::abs(d.z) : INFINITY;
  for (int guard = 0; guard < 4 * (g.nx + g.nz) + 4; ++guard) {
    const size_t cell = size_t(cz) * size_t(g.nx) + size_t(cx);
    candidates.insert(candidates.end(), g.prisms.begin() + g.start[cell], g.prisms.begin() + g.start[cell + 1]);
    if (std::min(tx, tz) >= g1) break;
    if (tx < tz) {
      cx += sx;
      tx += dtx;
    } else {
      cz += sz;
      tz += dtz;
    }
    if (cx < 0 || cx >= g.nx || cz < 0 || cz >= g.nz) break;
  }
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  // A prism whose box (padded by about 100 float steps of its coordinates)
  // the ray misses over [t0, t1] holds no tetrahedron the ray crosses:
  // skipped before its tetrahedra are made. The box is what a grazing ray,
  // above the layer for most of its walk, misses.
  uint64_t skipped = 0;
  for (uint32_t pi : candidates) {
    const FogPrism& prism = data_.prisms[pi];
    Aabb box;
    for (int v = 0; v < 3; ++v) {
      const vec3 b = prism.bottom[v] + data_.worldOffset;
      box.extend(b);
      box.extend(b + vec3(0.0f, prism.thickness[v], 0.0f));
    }
    const vec3 magnitude = glm::max(glm::abs(box.min), glm::abs(box.max));
    const vec3 pad(1e-5f * std::max({magnitude.x, magnitude.y, magnitude.z}) + 1e-3f);
    float e0, e1;
    if (!intersectAabb(ray.ray, Aabb{box.min - pad, box.max + pad}, t0, t1, e0, e1)) {
      ++skipped;
      continue;
    }
    tets.clear();
    fogPrismTetrahedra(prism, data_.worldOffset, data_.topScalar, ray.ray.origin, tets,
                       prismSun_.empty() ? nullptr : prismSun_[pi].data());
    for (size_t t = 0; t < tets.size(); ++t) {
      TetCrossing c;
      if (!crossTetrahedron(tets[t], ray.ray, t0, t1, c)) continue;
      float lo = 1.0f, hi = 0.0f;
      for (const TetVertex& v : tets[t].v) {
        lo = std::min(lo, v.sun);
        hi = std::max(hi, v.sun);
      }
      crossings.push_back(Crossing{c, pi, int(t), hi - lo > light_.edgeThreshold});
    }
  }
  exactPrisms_.fetch_add(candidates.size(), std::memory_order_relaxed);
  exactPrismsSkipped_.fetch_add(skipped, std::memory_order_relaxed);
  std::sort(crossings.begin(), crossings.end(), [](const Crossing& a, const Crossing& b) {
    return a.c.tEnter < b.c.tEnter || (a.c.tEnter == b.c.tEnter && (a.prism < b.prism || (a.prism == b.prism && a.tet < b.tet)));
  });
  // One segment per tetrahedron, front to back (merged into one where the
  // ray is the fog's alone); neighbours share faces, so rounding can only
  // make them touch, which is clamped away.
  const PreintegrationTable3D& table = *data_.table;
  double T = 1.0, depth = 0.0;
  dvec3 C(0.0);
  float first = -1.0f, last = tMin;
  auto emit = [&](const MediumSegment& seg) {
    if (ray.alone) {
      if (first < 0.0f) first = seg.tNear;
      C += T * dvec3(seg.radiance);
      depth += seg.opticalDepth;
      T *= std::exp(-double(seg.opticalDepth));
    } else {
      out.push_back(seg);
    }
  };
  // Sunlight as the projection takes it (ProjectionLight), except in the
  // reference (exact render and exact sunlight): there each tetrahedron's
  // stretch is split into pieces of half a terrain sample, each lit by
  // the sun at its middle.
  const bool pieces = sun_ && sun_->exact() && data_.render == FogRender::Exact;
  for (const Crossing& x : crossings) {
    const float a = std::max(x.c.tEnter, last), b = x.c.tExit;
    if (!(b > a)) continue;
    const float keep = (b - a) / (x.c.tExit - x.c.tEnter);
    const float sf = x.c.sBack + (x.c.sFront - x.c.sBack) * keep;  // the front clamped forward: interpolate
    const float kMean = std::max(0.0f, 0.5f * (x.c.kFront + x.c.kBack));
    last = b;
    const int n = pieces ? std::max(1, int(std::ceil((b - a) / light_.spacing))) : 1;
    for (int i = 0; i < n; ++i) {
      const float f0 = float(i) / float(n), f1 = float(i + 1) / float(n);
      const float pa = a + (b - a) * f0, pb = i + 1 == n ? b : a + (b - a) * f1;
      const float sa = sf + (x.c.sBack - sf) * f0, sb = i + 1 == n ? x.c.sBack : sf + (x.c.sBack - sf) * f1;
      const PreintegratedSample s = table.lookup(sa, sb, (pb - pa) * kMean);
      if (!(s.opticalDepth > 0.0f)) continue;
      float seen = 1.0f;
      if (!prismSun_.empty() && !x.edge)
        seen = std::clamp(0.5f * (x.c.sunBack + (x.c.sunFront - x.c.sunBack) * keep + x.c.sunBack), 0.0f, 1.0f);
      else if (sun_)
        seen = light_.meanVisibility(ray.ray, pa, pb - pa);
      emit(MediumSegment{pa, pb, s.opticalDepth, litRadiance(s.color, seen)});
    }
  }
  if (ray.alone && first >= 0.0f) out.push_back(MediumSegment{first, last, float(std::min(depth, 1.0e30)), vec3(C)});
}

}  // namespace nimbus
