#include "nimbus/terrain/terrain_lod.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "nimbus/engine/check.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

// The node's fan at integer offset (di, dj) from its centre, |di|, |dj| <= h,
// from the fan's centre value and the field at the corners and edge
// midpoints: both variants of the wedge's triangle (unsplit, split at the
// edge midpoint). `at(i, j)` reads the field.
template <class At>
void fanValues(At&& at, int ci, int cj, int h, int di, int dj, double& unsplit, double& split) {
  // Rotate the wedge that holds (di, dj) to the +x wedge (u >= |v|).
  int u, v, rot;
  if (di >= std::abs(dj)) {
    u = di, v = dj, rot = 0;
  } else if (-di >= std::abs(dj)) {
    u = -di, v = -dj, rot = 2;
  } else if (dj > 0) {
    u = dj, v = -di, rot = 1;
  } else {
    u = -dj, v = di, rot = 3;
  }
  auto back = [&](int uu, int vv) {  // canonical (u, v) -> grid
    switch (rot) {
      case 0: return at(ci + uu, cj + vv);
      case 2: return at(ci - uu, cj - vv);
      case 1: return at(ci - vv, cj + uu);
      default: return at(ci + vv, cj - uu);
    }
  };
  const double c = at(ci, cj), a = back(h, -h), b = back(h, h), m = back(h, 0);
  const double U = double(u) / double(h), V = double(v) / double(h);
  unsplit = c + U * (0.5 * (a + b) - c) + V * 0.5 * (b - a);
  if (v >= 0)
    split = c + (U - V) * (m - c) + V * (b - c);
  else
    split = c - V * (a - c) + (U + V) * (m - c);
}

uint64_t mix(uint64_t h, uint64_t x) {
  h ^= x + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
  return h;
}
uint64_t bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}

}  // namespace

size_t TerrainMesh::triangles() const {
  size_t n = 0;
  for (const TerrainTile& t : tiles) n += t.indices.size() / 3;
  return n;
}

size_t TerrainLod::bytes() const {
  return (error_.capacity() + d2_.capacity() + boxMin_.capacity() + boxMax_.capacity() + fogMax_.capacity() +
          weight_.capacity()) * sizeof(float) + culled_.capacity() +
         (refinedList_.capacity() + culledList_.capacity()) * sizeof(uint32_t) +
         refineTasks_.capacity() * sizeof(RefineTask) + [this] {
           size_t n = (refineTop_.refined.capacity() + refineTop_.culled.capacity()) * sizeof(uint32_t);
           for (const RefineOut& o : refineParts_) n += (o.refined.capacity() + o.culled.capacity()) * sizeof(uint32_t);
           return n;
         }();
}

float TerrainLod::propagationFactor(float C) { return (C + std::sqrt(2.5f)) / (2.0f * C); }

TerrainLod::TerrainLod(std::shared_ptr<const HeightField> terrain, std::shared_ptr<const HeightField> fogThickness,
                       float minimumAccuracy)
    : terrain_(std::move(terrain)), fog_(std::move(fogThickness)) {
  NIMBUS_CHECK(terrain_ && isPowerOfTwoPlusOne(terrain_->size()));
  NIMBUS_CHECK(!fog_ || fog_->size() == terrain_->size());
  n_ = terrain_->size();
  const size_t count = size_t(n_) * size_t(n_);
  error_.assign(count, 0.0f);
  d2_.assign(count, 0.0f);
  boxMin_.assign(count, 0.0f);
  boxMax_.assign(count, 0.0f);
  fogMax_.assign(count, 0.0f);
  weight_.assign(count, 0.0f);
  culled_.assign(count, 0);
  computeErrors();
  C_ = std::max(2.0f, minimumAccuracy);
  propagate();
}

void TerrainLod::setMinimumAccuracy(float C) {
  C = std::max(2.0f, C);
  if (C == C_) return;
  C_ = C;
  propagate();
}

void TerrainLod::computeErrors() {
  const HeightField& H = *terrain_;
  const HeightField* F = fog_.get();
  auto atH = [&](int i, int j) { return double(H.at(i, j)); };
  auto atF = [&](int i, int j) { return double(F->at(i, j)); };
  float lo = INFINITY, hi = -INFINITY;
  for (int j = 0; j < n_; ++j)
    for (int i = 0; i < n_; ++i) {
      lo = std::min(lo, H.at(i, j));
      hi = std::max(hi, H.at(i, j) + (F ? F->at(i, j) : 0.0f));
    }
  eyeOffsetMin_ = lo;
  eyeOffsetMax_ = hi;
  for (int h = 1; h <= (n_ - 1) / 2; h *= 2) {
    const int perAxis = (n_ - 1) / (2 * h);
    parallelFor(0, perAxis * perAxis, 1, [&](IndexRange r) {
      for (int k = r.begin(); k != r.end(); ++k) {
        const int ci = h + 2 * h * (k % perAxis), cj = h + 2 * h * (k / perAxis);
        double err = 0.0, fogMax = 0.0;
        float bmin = INFINITY, bmax = -INFINITY;
        for (int dj = -h; dj <= h; ++dj)
          for (int di = -h; di <= h; ++di) {
            const int i = ci + di, j = cj + dj;
            double u, s;
            fanValues(atH, ci, cj, h, di, dj, u, s);
            const double z = H.at(i, j);
            err = std::max({err, std::abs(z - u), std::abs(z - s)});
            float top = float(z);
            if (F) {
              fanValues(atF, ci, cj, h, di, dj, u, s);
              const double t = F->at(i, j);
              err = std::max({err, std::abs(t - u), std::abs(t - s)});
              fogMax = std::max(fogMax, t);
              top += float(t);
            }
            bmin = std::min(bmin, float(z));
            bmax = std::max(bmax, top);
          }
        const size_t c = index(ci, cj);
        error_[c] = float(err);
        fogMax_[c] = float(fogMax);
        boxMin_[c] = bmin;
        boxMax_[c] = bmax;
      }
    });
  }
}

void TerrainLod::propagate() {
  const float K = propagationFactor(C_);
  const float spacing = terrain_->blockSpacing();
  for (int h = 1; h <= (n_ - 1) / 2; h *= 2) {
    const int perAxis = (n_ - 1) / (2 * h);
    for (int b = 0; b < perAxis; ++b)
      for (int a = 0; a < perAxis; ++a) {
        const int ci = h + 2 * h * a, cj = h + 2 * h * b;
        float d2 = error_[index(ci, cj)] / (2.0f * float(h) * spacing);
        if (h >= 2) {
          const int q = h / 2;
          // Children, and the children of the edge neighbours that touch this node.
          const int offsets[12][2] = {{-q, -q}, {q, -q},      {-q, q},      {q, q},       {h + q, -q}, {h + q, q},
                                      {-h - q, -q}, {-h - q, q}, {-q, h + q}, {q, h + q}, {-q, -h - q}, {q, -h - q}};
          for (const auto& o : offsets) {
            const int i = ci + o[0], j = cj + o[1];
            if (i < 0 || j < 0 || i >= n_ || j >= n_) continue;
            d2 = std::max(d2, K * d2_[index(i, j)]);
          }
        }
        d2_[index(ci, cj)] = d2;
      }
  }
}

float TerrainLod::criterion(const vec3& eye, int ci, int cj, int h, const TerrainLodParams& p) const {
  const vec2 sp = terrain_->spacing();
  const float dx = eye.x - float(ci) * sp.x, dz = eye.z - float(cj) * sp.y;
  const float v = std::max({0.0f, eye.y - eyeOffsetMax_, eyeOffsetMin_ - eye.y});
  const float l = std::sqrt(dx * dx + dz * dz + v * v);
  const float d = 2.0f * float(h) * terrain_->blockSpacing();
  return l / (d * C_ * std::max(p.accuracy * d2_[index(ci, cj)], 1.0f));
}

bool TerrainLod::culled(int ci, int cj) const { return culled_[index(ci, cj)] != 0; }

namespace {
uint32_t allPlanes(const TerrainCulling& culling) {
  NIMBUS_CHECK(culling.planes.size() <= 32);
  return culling.planes.size() == 32 ? ~0u : (1u << culling.planes.size()) - 1u;
}
}  // namespace

bool TerrainLod::boxOutside(int ci, int cj, int h, const TerrainCulling& culling) const {
  uint32_t planes = allPlanes(culling);
  return boxOutside(ci, cj, h, culling, planes, planeTests_);
}

bool TerrainLod::boxOutside(int ci, int cj, int h, const TerrainCulling& culling, uint32_t& planes,
                            uint64_t& tests) const {
  if (planes == 0) return false;  // the parent's box lies inside every plane, and so does this one
  const vec2 sp = terrain_->spacing();
  const size_t c = index(ci, cj);
  vec3 lo(float(ci - h) * sp.x, boxMin_[c], float(cj - h) * sp.y), hi(float(ci + h) * sp.x, boxMax_[c], float(cj + h) * sp.y);
  // Shadows: the node darkens what lies away from the sun, down to the lowest sample.
  const vec3 s = culling.towardsSun;
  if (s.y > 0.0f) {
    const float reach = std::min((hi.y - eyeOffsetMin_) / std::max(s.y, 0.05f), std::max(terrain_->extent().x, terrain_->extent().y));
    const vec3 shift = -s * reach;
    lo = glm::min(lo, lo + shift);
    hi = glm::max(hi, hi + shift);
  }
  for (size_t k = 0; k < culling.planes.size(); ++k) {
    const uint32_t bit = 1u << k;
    if (!(planes & bit)) continue;
    ++tests;
    const vec4& pl = culling.planes[k];
    const vec3 n(pl);
    const vec3 far(n.x >= 0 ? hi.x : lo.x, n.y >= 0 ? hi.y : lo.y, n.z >= 0 ? hi.z : lo.z);
    if (glm::dot(n, far) < pl.w) return true;
    // Wholly inside this plane: so is every descendant, whose swept box lies
    // in this one (every step above is monotone in the box and the reach, so
    // this holds for the rounded values too): the plane is not asked again.
    const vec3 near(n.x >= 0 ? lo.x : hi.x, n.y >= 0 ? lo.y : hi.y, n.z >= 0 ? lo.z : hi.z);
    if (glm::dot(n, near) >= pl.w) planes &= ~bit;
  }
  return false;
}

void TerrainLod::refine(int ci, int cj, int h, const vec3& eye, const TerrainLodParams& p,
                        const TerrainCulling* culling, uint32_t planes, RefineOut& out,
                        std::vector<RefineTask>* defer, int deferHalf) {
  if (defer && h == deferHalf) {
    defer->push_back(RefineTask{ci, cj, h, planes});
    return;
  }
  const size_t c = index(ci, cj);
  if (culling && boxOutside(ci, cj, h, *culling, planes, out.planeTests)) {
    culled_[c] = 1;
    out.culled.push_back(uint32_t(c));
    return;
  }
  const float f = criterion(eye, ci, cj, h, p);
  if (!(f < 1.0f)) return;
  weight_[c] = p.morphing ? std::min(1.0f, 2.0f * (1.0f - f)) : 1.0f;
  out.refined.push_back(uint32_t(c));
  if (h < 2) return;
  const int q = h / 2;
  refine(ci - q, cj - q, q, eye, p, culling, planes, out, defer, deferHalf);
  refine(ci + q, cj - q, q, eye, p, culling, planes, out, defer, deferHalf);
  refine(ci - q, cj + q, q, eye, p, culling, planes, out, defer, deferHalf);
  refine(ci + q, cj + q, q, eye, p, culling, planes, out, defer, deferHalf);
}

void TerrainLod::update(const vec3& eye, const TerrainLodParams& params, const TerrainCulling* culling) {
  setMinimumAccuracy(params.minimumAccuracy);
  for (uint32_t c : refinedList_) weight_[c] = 0.0f;
  for (uint32_t c : culledList_) culled_[c] = 0;
  refinedList_.clear();
  culledList_.clear();
  const int r = rootHalf();
  const TerrainCulling* c = params.frustumCulling ? culling : nullptr;
  // The tree's top serially, down to nodes an eighth of the root's size
  // (up to 64), then those subtrees in parallel. Each node's weight and
  // culled flag are its own (the subtrees share none), so the state is the
  // serial walk's; the lists hold the same nodes, the top's first.
  const int deferHalf = r >= 64 ? r / 8 : 0;
  refineTop_.clear();
  refineTasks_.clear();
  refine(r, r, r, eye, params, c, c ? allPlanes(*c) : 0u, refineTop_, deferHalf ? &refineTasks_ : nullptr, deferHalf);
  if (refineParts_.size() < refineTasks_.size()) refineParts_.resize(refineTasks_.size());
  parallelFor(0, int(refineTasks_.size()), 1, [&](IndexRange range) {
    for (int k = range.begin(); k != range.end(); ++k) {
      const RefineTask& t = refineTasks_[size_t(k)];
      RefineOut& out = refineParts_[size_t(k)];
      out.clear();
      refine(t.ci, t.cj, t.h, eye, params, c, t.planes, out, nullptr, 0);
    }
  });
  refinedList_.insert(refinedList_.end(), refineTop_.refined.begin(), refineTop_.refined.end());
  culledList_.insert(culledList_.end(), refineTop_.culled.begin(), refineTop_.culled.end());
  planeTests_ = refineTop_.planeTests;
  for (size_t k = 0; k < refineTasks_.size(); ++k) {
    const RefineOut& part = refineParts_[k];
    refinedList_.insert(refinedList_.end(), part.refined.begin(), part.refined.end());
    culledList_.insert(culledList_.end(), part.culled.begin(), part.culled.end());
    planeTests_ += part.planeTests;
  }
}

namespace {

struct Value {
  float h = 0.0f, t = 0.0f;  // morphed height and fog thickness
  uint32_t sample = 0;       // j * N + i
  int i = 0, j = 0;          // the sample's column and row (no division to get them back)
};

// The root of one tile's subtree, with its corners' and centre's values.
struct TileRoot {
  int ci, cj, h;
  Value corner[4];
  Value centre;
};

struct Emitter {
  const TerrainLod& lod;
  const HeightField& H;
  const HeightField* F;
  int n;
  vec2 sp;  // metres between samples along x and z
  vec3 eye;
  int tileHalf;
  bool withFog;
  TerrainTile* target = nullptr;          // the tile a root's subtree fills (refilled in place)
  std::vector<FogPrism>* prisms = nullptr;  // its fog prisms
  std::vector<int32_t>* local = nullptr;    // dense map sample -> tile vertex for regular tiles
  TerrainTile* tile = nullptr;
  int tileI0 = 0, tileJ0 = 0, tileSpan = 0;
  std::vector<TileRoot>* roots = nullptr;  // set: record the tiles' roots, in order, instead of emitting them

  float w(int ci, int cj) const {
    if (ci < 0 || cj < 0 || ci >= n || cj >= n) return 0.0f;
    return lod.morphWeight(ci, cj);
  }
  Value make(int i, int j, float predH, float predT, float weight) const {
    Value v;
    v.sample = uint32_t(j) * uint32_t(n) + uint32_t(i);
    v.i = i;
    v.j = j;
    v.h = predH + weight * (H.at(i, j) - predH);
    v.t = F ? predT + weight * (F->at(i, j) - predT) : 0.0f;
    return v;
  }
  uint32_t vertex(const Value& v) {
    const int i = v.i, j = v.j;
    int32_t* slot = nullptr;
    if (tileSpan > 0) {
      slot = &(*local)[size_t(j - tileJ0) * size_t(tileSpan) + size_t(i - tileI0)];
      if (*slot >= 0) return uint32_t(*slot);
    } else {
      for (size_t k = 0; k < tile->samples.size(); ++k)
        if (tile->samples[k] == v.sample) return uint32_t(k);
    }
    const uint32_t id = uint32_t(tile->samples.size());
    tile->samples.push_back(v.sample);
    tile->positions.push_back(vec3(float(i) * sp.x - tile->origin.x, v.h, float(j) * sp.y - tile->origin.z));
    if (F) tile->fogTop.push_back(v.h + v.t);
    if (slot) *slot = int32_t(id);
    return id;
  }
  void triangle(const Value& c, const Value& a, const Value& b) {
    // Counter-clockwise seen from above (+y): c, b, a for the ring order used.
    tile->indices.push_back(vertex(c));
    tile->indices.push_back(vertex(b));
    tile->indices.push_back(vertex(a));
    if (withFog && F && (c.t > 0.0f || a.t > 0.0f || b.t > 0.0f)) {
      FogPrism p;
      const Value* vs[3] = {&c, &b, &a};
      for (int k = 0; k < 3; ++k) {
        const int i = vs[k]->i, j = vs[k]->j;
        p.bottom[k] = vec3(float(i) * sp.x, vs[k]->h, float(j) * sp.y);
        p.thickness[k] = vs[k]->t;
        p.sample[k] = vs[k]->sample;
      }
      prisms->push_back(p);
    }
  }
  void beginTile(int ci, int cj, int h) {
    tile = target;
    tile->samples.clear();
    tile->positions.clear();
    tile->fogTop.clear();
    tile->indices.clear();
    tile->node = uint32_t(cj) * uint32_t(n) + uint32_t(ci);
    tile->origin = vec3(float(ci - h) * sp.x, 0.0f, float(cj - h) * sp.y);
    if (h <= tileHalf) {
      tileI0 = ci - h, tileJ0 = cj - h, tileSpan = 2 * h + 1;
      // All -1 again (a reset through the vertices set would be cheaper, but
      // this fill also brings the map into the cache: measured faster).
      local->assign(size_t(tileSpan) * size_t(tileSpan), -1);
    } else {
      tileSpan = 0;  // a large leaf: at most 9 vertices
    }
  }
  void endTile() {
    uint64_t d = 1469598103934665603ull;
    for (const vec3& p : tile->positions) d = mix(mix(mix(d, bits(p.x)), bits(p.y)), bits(p.z));
    for (float t : tile->fogTop) d = mix(d, bits(t));
    for (uint32_t i : tile->indices) d = mix(d, i);
    tile->digest = d;
    tile = nullptr;
  }

  // corners: (-,-), (+,-), (+,+), (-,+)
  void visit(int ci, int cj, int h, const Value corner[4], const Value& centre) {
    if (lod.culled(ci, cj)) return;
    const float wN = lod.morphWeight(ci, cj);
    const bool leaf = !(wN > 0.0f) || h < 2;
    const bool starts = tile == nullptr && (h <= tileHalf || leaf);
    if (starts && roots) {
      roots->push_back(TileRoot{ci, cj, h, {corner[0], corner[1], corner[2], corner[3]}, centre});
      return;
    }
    if (starts) beginTile(ci, cj, h);
    // Edge midpoints: bottom (-z), right (+x), top (+z), left (-x).
    const int mid[4][2] = {{ci, cj - h}, {ci + h, cj}, {ci, cj + h}, {ci - h, cj}};
    const int nb[4][2] = {{ci, cj - 2 * h}, {ci + 2 * h, cj}, {ci, cj + 2 * h}, {ci - 2 * h, cj}};
    Value m[4];
    bool has[4];
    for (int e = 0; e < 4; ++e) {
      const Value& a = corner[e];
      const Value& b = corner[(e + 1) % 4];
      const float we = std::max(wN, w(nb[e][0], nb[e][1]));
      has[e] = we > 0.0f;
      if (has[e]) m[e] = make(mid[e][0], mid[e][1], 0.5f * (a.h + b.h), 0.5f * (a.t + b.t), we);
    }
    // The eye from the node centre in samples: the wedges' diagonals are the grid's.
    const float ex = eye.x / sp.x - float(ci), ez = eye.z / sp.y - float(cj);
    if (!leaf) {
      const int q = h / 2;
      // Quadrants back to front: the far side of x = ci first, then of z = cj.
      const bool sx = ex > 0.0f, sz = ez > 0.0f;
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
          const bool px = a == 0 ? !sx : sx, pz = b == 0 ? !sz : sz;  // child on the +x / +z side
          const int cornerIndex = px ? (pz ? 2 : 1) : (pz ? 3 : 0);
          const Value& X = corner[cornerIndex];
          const int cci = ci + (px ? q : -q), ccj = cj + (pz ? q : -q);
          const Value cc = make(cci, ccj, 0.5f * (centre.h + X.h), 0.5f * (centre.t + X.t), wN);
          Value k[4];
          if (!px && !pz) k[0] = corner[0], k[1] = m[0], k[2] = centre, k[3] = m[3];
          if (px && !pz) k[0] = m[0], k[1] = corner[1], k[2] = m[1], k[3] = centre;
          if (px && pz) k[0] = centre, k[1] = m[1], k[2] = corner[2], k[3] = m[2];
          if (!px && pz) k[0] = m[3], k[1] = centre, k[2] = m[2], k[3] = corner[3];
          visit(cci, ccj, q, k, cc);
        }
    } else {
      // Fan wedges back to front: by the sides of the diagonals x - z = 0 and x + z = 0.
      const bool e1 = ex - ez > 0.0f, e2 = ex + ez > 0.0f;
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
          const bool s1 = a == 0 ? !e1 : e1, s2 = b == 0 ? !e2 : e2;
          // (s1, s2): +x (1,1) -> edge 1; -z (1,0) -> edge 0; +z (0,1) -> edge 2; -x (0,0) -> edge 3.
          const int e = s1 ? (s2 ? 1 : 0) : (s2 ? 2 : 3);
          const Value& A = corner[e];
          const Value& B = corner[(e + 1) % 4];
          if (!has[e]) {
            triangle(centre, A, B);
            continue;
          }
          // Halves split by the axis through the centre: the one on A's side is far when the eye is on B's side.
          bool eyeOnB;
          switch (e) {
            case 0: eyeOnB = ex > 0.0f; break;   // A (-,-), B (+,-)
            case 1: eyeOnB = ez > 0.0f; break;   // A (+,-), B (+,+)
            case 2: eyeOnB = ex < 0.0f; break;   // A (+,+), B (-,+)
            default: eyeOnB = ez < 0.0f; break;  // A (-,+), B (-,-)
          }
          if (eyeOnB) {
            triangle(centre, A, m[e]);
            triangle(centre, m[e], B);
          } else {
            triangle(centre, m[e], B);
            triangle(centre, A, m[e]);
          }
        }
    }
    if (starts) endTile();
  }
};

}  // namespace

struct TerrainLod::MeshScratch {
  std::vector<TileRoot> roots;
  std::vector<std::vector<FogPrism>> prisms;  // per root, in the roots' order
  std::vector<TerrainTile> spare;             // tiles not used last frame, with their buffers
  // Each worker meshes into its own tile, then copies it into place (below).
  struct Work {
    std::vector<int32_t> local;  // the vertex map
    TerrainTile tile;
  };
  PerWorker<Work> work;
};

TerrainLod::TerrainLod(TerrainLod&&) noexcept = default;
TerrainLod::~TerrainLod() = default;

void TerrainLod::mesh(const vec3& eye, int tileHalf, bool withFog, TerrainMesh& out) const {
  if (!meshScratch_) meshScratch_ = std::make_unique<MeshScratch>();
  MeshScratch& scratch = *meshScratch_;
  // The tree above the tiles, serially: the tiles' roots in the visit's
  // (back-to-front) order. Then each tile's subtree on its own, in
  // parallel, each into its own tile and prisms, and the tiles and prisms
  // concatenated in that order: the serial traversal's output exactly.
  std::vector<TileRoot>& roots = scratch.roots;
  roots.clear();
  Emitter top{*this, *terrain_, fog_.get(), n_, terrain_->spacing(), eye, std::max(1, tileHalf), withFog};
  top.roots = &roots;
  const int r = rootHalf(), last = n_ - 1;
  auto corner = [&](int i, int j) { return top.make(i, j, 0.0f, 0.0f, 1.0f); };
  const Value c[4] = {corner(0, 0), corner(last, 0), corner(last, last), corner(0, last)};
  top.visit(r, r, r, c, corner(r, r));
  // One tile a root, refilled in place: last frame's tiles, then spare ones.
  std::vector<TerrainTile>& tiles = out.tiles;
  while (tiles.size() < roots.size() && !scratch.spare.empty()) {
    tiles.push_back(std::move(scratch.spare.back()));
    scratch.spare.pop_back();
  }
  tiles.resize(std::max(tiles.size(), roots.size()));
  if (scratch.prisms.size() < roots.size()) scratch.prisms.resize(roots.size());
  parallelFor(0, int(roots.size()), 1, [&](IndexRange range) {
    MeshScratch::Work& w = scratch.work.local();
    for (int k = range.begin(); k != range.end(); ++k) {
      const TileRoot& root = roots[size_t(k)];
      std::vector<FogPrism>& prisms = scratch.prisms[size_t(k)];
      prisms.clear();
      Emitter em{*this, *terrain_, fog_.get(), n_, terrain_->spacing(), eye, top.tileHalf, withFog};
      em.target = &w.tile;
      em.prisms = &prisms;
      em.local = &w.local;
      em.visit(root.ci, root.cj, root.h, root.corner, root.centre);
      // Copied into place: each buffer keeps the capacity of what it holds
      // (the slot's, of this tile in the frames before; the worker's, of the
      // largest tile it met), so none regrows once the sizes are reached.
      TerrainTile& slot = tiles[size_t(k)];
      slot.node = w.tile.node;
      slot.origin = w.tile.origin;
      slot.digest = w.tile.digest;
      slot.samples.assign(w.tile.samples.begin(), w.tile.samples.end());
      slot.positions.assign(w.tile.positions.begin(), w.tile.positions.end());
      slot.fogTop.assign(w.tile.fogTop.begin(), w.tile.fogTop.end());
      slot.indices.assign(w.tile.indices.begin(), w.tile.indices.end());
    }
  });
  // Tiles without triangles out, the order kept; what is left over goes spare.
  size_t kept = 0;
  for (size_t k = 0; k < roots.size(); ++k)
    if (!tiles[k].indices.empty()) std::swap(tiles[kept++], tiles[k]);
  while (tiles.size() > kept) {
    scratch.spare.push_back(std::move(tiles.back()));
    tiles.pop_back();
  }
  out.fogPrisms.clear();
  for (size_t k = 0; k < roots.size(); ++k)
    out.fogPrisms.insert(out.fogPrisms.end(), scratch.prisms[k].begin(), scratch.prisms[k].end());
}

}  // namespace nimbus
