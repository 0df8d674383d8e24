#include "nimbus/clouds/cloud_lod.h"

#include <functional>

#include "nimbus/engine/check.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/media/tetrahedra.h"

namespace nimbus {

namespace {

int index27(int a, int b, int c) { return a + 3 * b + 9 * c; }
int cornerIndex27(int corner) { return index27((corner & 1) * 2, ((corner >> 1) & 1) * 2, ((corner >> 2) & 1) * 2); }

// Predictor of non-corner point q (27-index coordinates a, b, c) from the
// 27 values (only corners and already-known coarser points are read):
// edges from their ends, faces from the face's diagonal in the node's
// tetrahedra, the centre from the central tetrahedron.
float predictor(const float v[27], int a, int b, int c, int parity) {
  const int q[3] = {a, b, c};
  int ones = 0;
  for (int x : q) ones += x == 1;
  const int* central = cube::centralCorners(parity);
  if (ones == 1) {  // edge midpoint: the mean of its ends
    int lo[3] = {a, b, c}, hi[3] = {a, b, c};
    for (int i = 0; i < 3; ++i)
      if (q[i] == 1) lo[i] = 0, hi[i] = 2;
    return 0.5f * (v[index27(lo[0], lo[1], lo[2])] + v[index27(hi[0], hi[1], hi[2])]);
  }
  if (ones == 2) {  // face midpoint: the mean of the two central-tetrahedron corners on this face
    int axis = 0;
    for (int i = 0; i < 3; ++i)
      if (q[i] != 1) axis = i;
    const int side = q[axis] / 2;
    float sum = 0.0f;
    int found = 0;
    for (int i = 0; i < 4; ++i) {
      const int corner = central[i];
      if (((corner >> axis) & 1) == side) {
        sum += v[cornerIndex27(corner)];
        ++found;
      }
    }
    return found == 2 ? 0.5f * sum : sum / float(std::max(found, 1));
  }
  // Centre: the mean of the central tetrahedron's corners (in a fixed order).
  return 0.25f * (v[cornerIndex27(central[0])] + v[cornerIndex27(central[1])] + v[cornerIndex27(central[2])] +
                  v[cornerIndex27(central[3])]);
}

}  // namespace

CloudLod::CloudLod(std::shared_ptr<const CloudField> field, float minimumAccuracy) : field_(std::move(field)) {
  levels_ = field_->rootLevel();
  levelOffset_.assign(size_t(levels_) + 1, 0);
  levelCount_.assign(size_t(levels_) + 1, glm::ivec3(0));
  size_t total = 0;
  for (int l = 1; l <= levels_; ++l) {
    levelCount_[size_t(l)] = (field_->dims() - 1) >> l;
    levelOffset_[size_t(l)] = total;
    const glm::ivec3 c = levelCount_[size_t(l)];
    total += size_t(c.x) * size_t(c.y) * size_t(c.z);
  }
  errorQ_.assign(total, 0);
  localError_.assign(total, 0.0f);
  morph_.assign(total, 0.0f);
  stamp_.assign(total, 0);
  computeErrors(minimumAccuracy);
}

glm::ivec3 CloudLod::nodeCount(int level) const { return levelCount_[size_t(level)]; }

size_t CloudLod::slot(int level, const glm::ivec3& n) const {
  const glm::ivec3 c = levelCount_[size_t(level)];
  return levelOffset_[size_t(level)] + (size_t(n.z) * size_t(c.y) + size_t(n.y)) * size_t(c.x) + size_t(n.x);
}

bool CloudLod::inDomain(int level, const glm::ivec3& n) const {
  const glm::ivec3 c = levelCount_[size_t(level)];
  return n.x >= 0 && n.y >= 0 && n.z >= 0 && n.x < c.x && n.y < c.y && n.z < c.z;
}

void CloudLod::computeErrors(float minimumAccuracy) {
  const CloudField& f = *field_;
  const float fScale = f.maxDensity() > 0.0f ? 1.0f / f.maxDensity() : 0.0f;
  const float gScale = f.maxLight() > 0.0f ? 1.0f / f.maxLight() : 0.0f;
  // Local errors, level by level in parallel.
  for (int l = 1; l <= levels_; ++l) {
    const glm::ivec3 c = levelCount_[size_t(l)];
    const int h = 1 << (l - 1);
    parallelFor(0, c.z, 1, [&](IndexRange r) {
      float vf[27], vg[27];
      for (int z = r.begin(); z != r.end(); ++z)
        for (int y = 0; y < c.y; ++y)
          for (int x = 0; x < c.x; ++x) {
            const glm::ivec3 n(x, y, z), base = n << l;
            for (int k = 0; k < 3; ++k)
              for (int j = 0; j < 3; ++j)
                for (int i = 0; i < 3; ++i) {
                  const size_t p = f.index(base + glm::ivec3(i, j, k) * h);
                  vf[index27(i, j, k)] = f.density()[p];
                  vg[index27(i, j, k)] = f.light()[p];
                }
            const int parity = (x + y + z) & 1;
            float d = 0.0f;
            for (int k = 0; k < 3; ++k)
              for (int j = 0; j < 3; ++j)
                for (int i = 0; i < 3; ++i) {
                  if (i != 1 && j != 1 && k != 1) continue;  // corners are exact
                  const int q = index27(i, j, k);
                  d = std::max(d, std::abs(vf[q] - predictor(vf, i, j, k, parity)) * fScale);
                  d = std::max(d, std::abs(vg[q] - predictor(vg, i, j, k, parity)) * gScale);
                }
            localError_[slot(l, n)] = d;
          }
    });
  }
  float maxLocal = 0.0f;
  for (float d : localError_) maxLocal = std::max(maxLocal, d);
  errorScale_ = maxLocal > 0.0f ? maxLocal / 65535.0f : 1.0f;
  // K_max of Eq. 4 (C >= 1 keeps it in (0, 1]).
  const float C = std::max(minimumAccuracy, 1.0f);
  errorsMinimumAccuracy_ = minimumAccuracy;
  kMax_ = C / (2.0f * C - 0.5f * std::sqrt(3.0f));
  // Bottom-up propagation on the quantised values (Eq. 5), rounding up, so
  // that Q(parent) >= K_max Q(child) holds exactly.
  auto quantise = [&](float d) { return uint16_t(std::min(65535.0f, std::ceil(d / errorScale_))); };
  for (int l = 1; l <= levels_; ++l) {
    const glm::ivec3 c = levelCount_[size_t(l)];
    for (int z = 0; z < c.z; ++z)
      for (int y = 0; y < c.y; ++y)
        for (int x = 0; x < c.x; ++x) {
          const glm::ivec3 n(x, y, z);
          float d = localError_[slot(l, n)];
          if (l >= 2)
            for (int ch = 0; ch < 8; ++ch) {
              const glm::ivec3 child = (n << 1) + glm::ivec3(ch & 1, (ch >> 1) & 1, (ch >> 2) & 1);
              d = std::max(d, kMax_ * float(errorQ_[slot(l - 1, child)]) * errorScale_);
            }
          uint16_t q = quantise(d);
          // Guard against rounding in d / scale: the inequality must hold on the integers.
          if (l >= 2)
            for (int ch = 0; ch < 8; ++ch) {
              const glm::ivec3 child = (n << 1) + glm::ivec3(ch & 1, (ch >> 1) & 1, (ch >> 2) & 1);
              while (q < 65535 && float(q) < kMax_ * float(errorQ_[slot(l - 1, child)])) ++q;
            }
          errorQ_[slot(l, n)] = q;
        }
  }
}

float CloudLod::error(int level, const glm::ivec3& n) const { return float(errorQ_[slot(level, n)]) * errorScale_; }
float CloudLod::localError(int level, const glm::ivec3& n) const { return localError_[slot(level, n)]; }

bool CloudLod::refined(int level, const glm::ivec3& n) const {
  if (level < 1 || !inDomain(level, n)) return false;
  const size_t s = slot(level, n);
  return stamp_[s] == frame_ && morph_[s] > 0.0f;
}

float CloudLod::morphFactor(int level, const glm::ivec3& n) const {
  const size_t s = slot(level, n);
  return stamp_[s] == frame_ ? morph_[s] : 0.0f;
}

void CloudLod::update(const vec3& eye, const CloudLodParams& params) {
  if (params.minimumAccuracy != errorsMinimumAccuracy_) computeErrors(params.minimumAccuracy);
  ++frame_;
  refinedThisFrame_ = 0;
  const glm::ivec3 roots = levelCount_[size_t(levels_)];
  for (int z = 0; z < roots.z; ++z)
    for (int y = 0; y < roots.y; ++y)
      for (int x = 0; x < roots.x; ++x) visitUpdate(levels_, glm::ivec3(x, y, z), eye, params);
}

float CloudLod::refinementValue(int level, const glm::ivec3& n, const vec3& eye, const CloudLodParams& params) const {
  const float s = float(1 << level);
  const vec3 centre = (vec3(n) + 0.5f) * s;
  const float d = glm::length(eye - centre);
  return d > 0.0f ? s * params.minimumAccuracy * std::max(params.accuracy * error(level, n), 1.0f) / d : INFINITY;
}

void CloudLod::visitUpdate(int level, const glm::ivec3& n, const vec3& eye, const CloudLodParams& params) {
  // Eq. 1; refine when e > 1.
  const float e = refinementValue(level, n, eye, params);
  float morph = std::clamp(e - 1.0f, 0.0f, 1.0f);  // Eq. 6
  if (!params.morphing) morph = e > 1.0f ? 1.0f : 0.0f;
  const size_t sl = slot(level, n);
  morph_[sl] = morph;
  stamp_[sl] = frame_;
  if (!(e > 1.0f)) return;
  ++refinedThisFrame_;
  if (level >= 2)
    for (int c = 0; c < 8; ++c)
      visitUpdate(level - 1, (n << 1) + glm::ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1), eye, params);
}

float CloudLod::sharerWeight(int level, const glm::ivec3& n, const glm::ivec3& point) const {
  // The same-level nodes for which `point` is the same kind of point: along
  // an axis where it sits at a node boundary, the nodes on both sides.
  glm::ivec3 lo, hi;
  for (int a = 0; a < 3; ++a) {
    if ((point[a] >> (level - 1)) & 1) {  // an odd multiple of the half size: inside node n
      lo[a] = hi[a] = n[a];
    } else {
      hi[a] = point[a] >> level;
      lo[a] = hi[a] - 1;
    }
  }
  float w = 1.0f;
  for (int z = lo.z; z <= hi.z; ++z)
    for (int y = lo.y; y <= hi.y; ++y)
      for (int x = lo.x; x <= hi.x; ++x) {
        const glm::ivec3 m(x, y, z);
        if (!inDomain(level, m)) continue;  // outside the lattice: left out of the min
        w = std::min(w, refined(level, m) ? morphFactor(level, m) : 0.0f);
      }
  return w;
}

void CloudLod::morphNode(int level, const glm::ivec3& n, const float cf[8], const float cg[8], float vf[27],
                         float vg[27]) const {
  const CloudField& f = *field_;
  const int h = 1 << (level - 1);
  const glm::ivec3 base = n << level;
  const int parity = (n.x + n.y + n.z) & 1;
  for (int c = 0; c < 8; ++c) {
    vf[cornerIndex27(c)] = cf[c];
    vg[cornerIndex27(c)] = cg[c];
  }
  // Edges first, then faces, then the centre: each predictor reads corners only.
  for (int ones = 1; ones <= 3; ++ones)
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) {
          if ((i == 1) + (j == 1) + (k == 1) != ones) continue;
          const glm::ivec3 p = base + glm::ivec3(i, j, k) * h;
          const float w = sharerWeight(level, n, p);
          const size_t at = f.index(p);
          const int q = index27(i, j, k);
          vf[q] = (1.0f - w) * predictor(vf, i, j, k, parity) + w * f.density()[at];
          vg[q] = (1.0f - w) * predictor(vg, i, j, k, parity) + w * f.light()[at];
        }
}

CloudMesh CloudLod::mesh(const vec3& eye, const std::vector<vec4>& frustum, float zeroDensity) const {
  const CloudField& f = *field_;
  auto outside = [&](const glm::ivec3& mn, int size) {
    for (const vec4& pl : frustum) {
      bool allOut = true;
      for (int c = 0; c < 8 && allOut; ++c) {
        const vec3 p = vec3(mn + glm::ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1) * size);
        allOut = glm::dot(vec3(pl), p) < pl.w;
      }
      if (allOut) return true;
    }
    return false;
  };
  // Back to front: along each axis the far side of the eye first.
  auto farFirst = [&](float eyeCoord, float split, int order[2]) {
    if (eyeCoord < split) {
      order[0] = 1;
      order[1] = 0;
    } else {
      order[0] = 0;
      order[1] = 1;
    }
  };
  // One root's subtree into `out`, depth first, back to front.
  std::function<int32_t(CloudMesh&, int, const glm::ivec3&, const float*, const float*)> visit =
      [&](CloudMesh& out, int level, const glm::ivec3& n, const float* cf, const float* cg) -> int32_t {
    const int size = 1 << level;
    const glm::ivec3 mn = n * size;
    if (!frustum.empty() && outside(mn, size)) return -1;
    const int32_t self = int32_t(out.nodes.size());
    out.nodes.push_back(CloudMesh::Node{mn, level, {-1, -1, -1, -1, -1, -1, -1, -1}, -1});
    if (level >= 1 && refined(level, n)) {
      float vf[27], vg[27];
      morphNode(level, n, cf, cg, vf, vg);
      const vec3 mid = vec3(mn) + 0.5f * float(size);
      int ox[2], oy[2], oz[2];
      farFirst(eye.x, mid.x, ox);
      farFirst(eye.y, mid.y, oy);
      farFirst(eye.z, mid.z, oz);
      for (int a : ox)
        for (int b : oy)
          for (int c : oz) {
            float chf[8], chg[8];
            for (int k = 0; k < 8; ++k) {
              const int q = index27(a + (k & 1), b + ((k >> 1) & 1), c + ((k >> 2) & 1));
              chf[k] = vf[q];
              chg[k] = vg[q];
            }
            const int32_t ci = visit(out, level - 1, (n << 1) + glm::ivec3(a, b, c), chf, chg);
            out.nodes[size_t(self)].child[a + 2 * b + 4 * c] = ci;
          }
      return self;
    }
    // A leaf: the zero-opacity test on its morphed densities.
    float maxF = -INFINITY;
    for (int k = 0; k < 8; ++k) maxF = std::max(maxF, cf[k]);
    if (maxF <= zeroDensity) {
      out.nodes.pop_back();
      return -1;
    }
    CloudLeaf leaf;
    leaf.min = mn;
    leaf.level = level;
    leaf.parity = (n.x + n.y + n.z) & 1;
    std::copy(cf, cf + 8, leaf.f);
    std::copy(cg, cg + 8, leaf.g);
    out.nodes[size_t(self)].leaf = int32_t(out.leaves.size());
    out.leaves.push_back(leaf);
    return self;
  };
  // Roots in a painter's order over the root grid, along each axis far to near.
  const glm::ivec3 roots = levelCount_[size_t(levels_)];
  const int rs = 1 << levels_;
  auto axisOrder = [&](int count, float eyeCoord) {
    std::vector<int> order;
    const int e = std::clamp(int(std::floor(eyeCoord / float(rs))), -1, count);
    for (int i = 0; i < std::min(e, count); ++i) order.push_back(i);
    for (int i = count - 1; i > std::max(e, -1); --i) order.push_back(i);
    if (e >= 0 && e < count) order.push_back(e);
    return order;
  };
  std::vector<glm::ivec3> order;
  for (int x : axisOrder(roots.x, eye.x))
    for (int y : axisOrder(roots.y, eye.y))
      for (int z : axisOrder(roots.z, eye.z)) order.push_back(glm::ivec3(x, y, z));
  // The roots' subtrees in parallel, each into its own mesh, then
  // concatenated in the roots' order with their indices moved: the serial
  // depth-first visit's mesh exactly (it emits one root's subtree after
  // the other).
  std::vector<CloudMesh> parts(order.size());
  std::vector<int32_t> partRoot(order.size(), -1);
  parallelFor(0, int(order.size()), 1, [&](IndexRange range) {
    for (int i = range.begin(); i != range.end(); ++i) {
      const glm::ivec3 n = order[size_t(i)], mn = n * rs;
      float cf[8], cg[8];
      for (int k = 0; k < 8; ++k) {
        const size_t p = f.index(mn + glm::ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1) * rs);
        cf[k] = f.density()[p];
        cg[k] = f.light()[p];
      }
      partRoot[size_t(i)] = visit(parts[size_t(i)], levels_, n, cf, cg);
    }
  });
  CloudMesh out;
  size_t nodes = 0, leaves = 0;
  for (const CloudMesh& part : parts) {
    nodes += part.nodes.size();
    leaves += part.leaves.size();
  }
  out.nodes.reserve(nodes);
  out.leaves.reserve(leaves);
  for (size_t i = 0; i < parts.size(); ++i) {
    const int32_t nodeBase = int32_t(out.nodes.size()), leafBase = int32_t(out.leaves.size());
    for (CloudMesh::Node node : parts[i].nodes) {
      for (int32_t& c : node.child)
        if (c >= 0) c += nodeBase;
      if (node.leaf >= 0) node.leaf += leafBase;
      out.nodes.push_back(node);
    }
    out.leaves.insert(out.leaves.end(), parts[i].leaves.begin(), parts[i].leaves.end());
    if (partRoot[i] >= 0) out.roots.push_back(partRoot[i] + nodeBase);
  }
  return out;
}

float CloudLod::evaluate(const vec3& p, bool light) const {
  const CloudField& f = *field_;
  const int rs = 1 << levels_;
  const vec3 q = glm::clamp(p, vec3(0.0f), vec3(f.dims() - 1));
  glm::ivec3 n = glm::min(glm::ivec3(q) / rs, levelCount_[size_t(levels_)] - 1);
  float cf[8], cg[8];
  for (int k = 0; k < 8; ++k) {
    const size_t at = f.index(n * rs + glm::ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1) * rs);
    cf[k] = f.density()[at];
    cg[k] = f.light()[at];
  }
  int level = levels_;
  while (level >= 1 && refined(level, n)) {
    float vf[27], vg[27];
    morphNode(level, n, cf, cg, vf, vg);
    const int half = 1 << (level - 1);
    const glm::ivec3 local = glm::min(glm::ivec3((q - vec3(n << level)) / float(half)), glm::ivec3(1));
    for (int k = 0; k < 8; ++k) {
      const int idx = index27(local.x + (k & 1), local.y + ((k >> 1) & 1), local.z + ((k >> 2) & 1));
      cf[k] = vf[idx];
      cg[k] = vg[idx];
    }
    n = (n << 1) + local;
    --level;
  }
  const int size = 1 << level;
  const vec3 u = glm::clamp((q - vec3(n * size)) / float(size), vec3(0.0f), vec3(1.0f));
  return cube::evaluate(light ? cg : cf, (n.x + n.y + n.z) & 1, u);
}

}  // namespace nimbus
