#include "nimbus/volumes/shear_warp.h"

#include "nimbus/engine/parallel.h"

#include <atomic>
#include <bit>

namespace nimbus {

namespace {
// Value of voxel (a, b, k) of a grid viewed along principal axis c.
inline float voxel(const VolumeGrid& g, const glm::ivec3& ax, int a, int b, int k) {
  glm::ivec3 p;
  p[ax.x] = k;
  p[ax.y] = a;
  p[ax.z] = b;
  return g.at(p.x, p.y, p.z);
}
}  // namespace

BinaryShearWarp::BinaryShearWarp(std::shared_ptr<const VolumeGrid> grid, std::shared_ptr<const TransferFunction> tf,
                                 float unitDistance)
    : grid_(std::move(grid)), tf_(std::move(tf)), unitDistance_(unitDistance) {
  for (int c = 0; c < 3; ++c) {
    const glm::ivec3 ax = axes(c);
    const int K = dims(ax.x), A = dims(ax.y) - 1, B = dims(ax.z) - 1, W = wordsPerColumn(c);
    base_[c].assign(size_t(A) * size_t(B) * size_t(W), 0);
    parallelFor(0, B, 1, [&](IndexRange r) {
      for (int j = r.begin(); j != r.end(); ++j)
        for (int i = 0; i < A; ++i)
          for (int k = 0; k < K; ++k) {
            // Eq. 4.2, on the value range of the cell's four in-slice corners.
            const float v0 = voxel(*grid_, ax, i, j, k), v1 = voxel(*grid_, ax, i + 1, j, k);
            const float v2 = voxel(*grid_, ax, i, j + 1, k), v3 = voxel(*grid_, ax, i + 1, j + 1, k);
            const float lo = std::min({v0, v1, v2, v3}), hi = std::max({v0, v1, v2, v3});
            if (tf_->maxExtinction(lo, hi) > 0.0)
              base_[c][(size_t(j) * size_t(A) + size_t(i)) * size_t(W) + size_t(k / 64)] |= uint64_t(1) << (k % 64);
          }
    });
  }
}

size_t BinaryShearWarp::setBits(int axis) const {
  size_t n = 0;
  for (uint64_t w : base_[axis]) n += size_t(std::popcount(w));
  return n;
}

int BinaryShearWarp::firstSlice(const uint64_t* column, int words, bool frontIsLow) {
  if (frontIsLow) {
    for (int w = 0; w < words; ++w)
      if (column[w]) return 64 * w + std::countr_zero(column[w]);
  } else {
    for (int w = words - 1; w >= 0; --w)
      if (column[w]) return 64 * w + 63 - std::countl_zero(column[w]);
  }
  return -1;
}

BinaryShearWarp::Shear BinaryShearWarp::shearFor(const vec3& d) const {
  Shear s;
  const vec3 ad = glm::abs(d);
  s.axis = ad.x >= ad.y && ad.x >= ad.z ? 0 : (ad.y >= ad.z ? 1 : 2);
  const glm::ivec3 ax = axes(s.axis);
  s.frontIsLow = d[s.axis] > 0.0f;
  s.rate = vec2(d[ax.y] / d[ax.x], d[ax.z] / d[ax.x]);  // |rate| <= 1 on the principal axis
  const int K = dims(ax.x);
  s.offset.resize(size_t(K));
  for (int k = 0; k < K; ++k)
    s.offset[size_t(k)] = glm::ivec2(int(std::floor(float(k) * s.rate.x)), int(std::floor(float(k) * s.rate.y)));
  // A fixed intermediate image per axis (room for any shear up to 45 degrees),
  // so that incremental shears never resize it.
  s.origin = glm::ivec2(K - 1);
  s.width = dims(ax.y) - 1 + 2 * (K - 1);
  s.height = dims(ax.z) - 1 + 2 * (K - 1);
  return s;
}

std::vector<uint64_t> BinaryShearWarp::shearedFromScratch(const Shear& s) const {
  const glm::ivec3 ax = axes(s.axis);
  const int K = dims(ax.x), A = dims(ax.y) - 1, B = dims(ax.z) - 1, W = wordsPerColumn(s.axis);
  std::vector<uint64_t> out(size_t(s.width) * size_t(s.height) * size_t(W), 0);
  const std::vector<uint64_t>& base = base_[s.axis];
  for (int k = 0; k < K; ++k) {
    const uint64_t bit = uint64_t(1) << (k % 64);
    const int w = k / 64;
    // Column (u, v) holds cell (u - origin + offset[k]) of slice k.
    const glm::ivec2 shift = s.origin - s.offset[size_t(k)];
    for (int j = 0; j < B; ++j)
      for (int i = 0; i < A; ++i)
        if (base[(size_t(j) * size_t(A) + size_t(i)) * size_t(W) + size_t(w)] & bit)
          out[(size_t(j + shift.y) * size_t(s.width) + size_t(i + shift.x)) * size_t(W) + size_t(w)] |= bit;
  }
  return out;
}

bool BinaryShearWarp::applyShear(const Shear& t) {
  const int W = wordsPerColumn(t.axis);
  bool incremental = haveShear_ && current_.axis == t.axis;
  if (incremental)
    for (size_t k = 0; k < t.offset.size() && incremental; ++k) {
      const glm::ivec2 d = t.offset[k] - current_.offset[k];
      incremental = std::abs(d.x) <= 1 && std::abs(d.y) <= 1;
    }
  if (!incremental) {
    sheared_ = shearedFromScratch(t);
    current_ = t;
    haveShear_ = true;
    return false;
  }
  // Slices whose cell offset grows by one read their bits from the next
  // column, those that shrink from the previous one: m = (m & ~s) | (m' & s).
  std::vector<uint64_t> plusX(size_t(W), 0), minusX(size_t(W), 0), plusY(size_t(W), 0), minusY(size_t(W), 0);
  for (size_t k = 0; k < t.offset.size(); ++k) {
    const glm::ivec2 d = t.offset[k] - current_.offset[k];
    const uint64_t bit = uint64_t(1) << (k % 64);
    if (d.x > 0) plusX[k / 64] |= bit;
    if (d.x < 0) minusX[k / 64] |= bit;
    if (d.y > 0) plusY[k / 64] |= bit;
    if (d.y < 0) minusY[k / 64] |= bit;
  }
  const int w = t.width, h = t.height;
  auto word = [&](int u, int v, int i) -> uint64_t& { return sheared_[(size_t(v) * size_t(w) + size_t(u)) * size_t(W) + size_t(i)]; };
  auto read = [&](int u, int v, int i) -> uint64_t {
    return u < 0 || v < 0 || u >= w || v >= h ? 0 : sheared_[(size_t(v) * size_t(w) + size_t(u)) * size_t(W) + size_t(i)];
  };
  for (int i = 0; i < W; ++i) {
    if (plusX[size_t(i)] | minusX[size_t(i)])
      for (int v = 0; v < h; ++v) {
        if (plusX[size_t(i)])  // new(u) = old(u + 1): ascending u reads old values
          for (int u = 0; u < w; ++u) word(u, v, i) = (word(u, v, i) & ~plusX[size_t(i)]) | (read(u + 1, v, i) & plusX[size_t(i)]);
        if (minusX[size_t(i)])  // new(u) = old(u - 1): descending u
          for (int u = w - 1; u >= 0; --u) word(u, v, i) = (word(u, v, i) & ~minusX[size_t(i)]) | (read(u - 1, v, i) & minusX[size_t(i)]);
      }
    if (plusY[size_t(i)] | minusY[size_t(i)])
      for (int u = 0; u < w; ++u) {
        if (plusY[size_t(i)])
          for (int v = 0; v < h; ++v) word(u, v, i) = (word(u, v, i) & ~plusY[size_t(i)]) | (read(u, v + 1, i) & plusY[size_t(i)]);
        if (minusY[size_t(i)])
          for (int v = h - 1; v >= 0; --v) word(u, v, i) = (word(u, v, i) & ~minusY[size_t(i)]) | (read(u, v - 1, i) & minusY[size_t(i)]);
      }
  }
  current_ = t;
  return true;
}

float BinaryShearWarp::classify(float value, float length, vec3& color) const {
  color = tf_->color(value);
  return float(-std::expm1(-tf_->extinction(value) * double(length)));
}

vec3 BinaryShearWarp::shade(const glm::ivec3& ax, int k, float a, float b, const vec3& directionIndex) const {
  // Central-difference gradient at the sample (Eq. 4.4), headlight Lambert (Eq. 4.3).
  const VolumeGrid& g = *grid_;
  vec3 p;
  p[ax.x] = float(k);
  p[ax.y] = a;
  p[ax.z] = b;
  vec3 grad;
  for (int i = 0; i < 3; ++i) {
    vec3 e(0.0f);
    e[i] = 1.0f;
    grad[i] = 0.5f * (g.sample(p + e) - g.sample(p - e)) / g.spacing()[i];
  }
  const float len = glm::length(grad);
  const vec3 dVol = glm::normalize(directionIndex * g.spacing());
  const float lambert = len > 0.0f ? std::abs(glm::dot(grad / len, dVol)) : 1.0f;
  return vec3(0.25f + 0.75f * lambert);
}

namespace {

struct Frame {
  vec3 right, up;
};
Frame frameOf(const OrthoView& v) {
  const vec3 right = glm::normalize(glm::cross(v.direction, v.up));
  return Frame{right, glm::cross(right, v.direction)};
}

}  // namespace

ShearWarpImage BinaryShearWarp::render(const OrthoView& view, ShearWarpShading shading, bool useMask,
                                       float termination) {
  const VolumeGrid& g = *grid_;
  const vec3 dIndex = view.direction / g.spacing();
  const Shear s = shearFor(dIndex);
  if (useMask) applyShear(s);
  const glm::ivec3 ax = axes(s.axis);
  const int K = dims(ax.x), A = dims(ax.y), B = dims(ax.z), W = wordsPerColumn(s.axis);
  const float sliceLength = g.spacing()[s.axis] / std::abs(view.direction[s.axis]) / unitDistance_;

  // Intermediate image: one composited ray per base column (u, v).
  std::vector<vec4> inter(size_t(s.width) * size_t(s.height), vec4(0.0f));
  std::vector<float> interDepth(inter.size(), INFINITY);
  std::atomic<uint64_t> samples{0};
  parallelFor(0, s.height, 1, [&](IndexRange rows) {
    uint64_t classified = 0;
    std::vector<uint64_t> column(static_cast<size_t>(W), 0);
    for (int v = rows.begin(); v != rows.end(); ++v) {
      for (int u = 0; u < s.width; ++u) {
        const size_t at = size_t(v) * size_t(s.width) + size_t(u);
        if (useMask) {
          std::copy_n(&sheared_[at * size_t(W)], W, column.begin());
        } else {
          std::fill(column.begin(), column.end(), ~uint64_t(0));  // every slice
          if (K % 64) column[size_t(W - 1)] &= (uint64_t(1) << (K % 64)) - 1;
        }
        vec3 color(0.0f);
        float T = 1.0f, depth = INFINITY;
        for (;;) {
          const int k = firstSlice(column.data(), W, s.frontIsLow);
          if (k < 0) break;
          column[size_t(k / 64)] &= ~(uint64_t(1) << (k % 64));
          // Cell and fraction exactly as the mask was sheared: col = u - origin + floor(k rate).
          const glm::ivec2 cell = glm::ivec2(u, v) - s.origin + s.offset[size_t(k)];
          if (cell.x < 0 || cell.y < 0 || cell.x >= A - 1 || cell.y >= B - 1) continue;
          const vec2 frac = float(k) * s.rate - vec2(s.offset[size_t(k)]);
          const float v00 = voxel(g, ax, cell.x, cell.y, k), v10 = voxel(g, ax, cell.x + 1, cell.y, k);
          const float v01 = voxel(g, ax, cell.x, cell.y + 1, k), v11 = voxel(g, ax, cell.x + 1, cell.y + 1, k);
          const float value = glm::mix(glm::mix(v00, v10, frac.x), glm::mix(v01, v11, frac.x), frac.y);
          vec3 c;
          ++classified;
          const float alpha = classify(value, sliceLength, c);
          if (alpha <= 0.0f) continue;
          if (depth == INFINITY) depth = float(k);
          if (shading == ShearWarpShading::FirstHitShaded) {
            color = c * shade(ax, k, float(cell.x) + frac.x, float(cell.y) + frac.y, dIndex);
            T = 0.0f;
            break;
          }
          // Front to back with the transparency *before* the sample (the
          // thesis's code multiplies first, which under-weights every sample).
          color += T * alpha * c;
          T *= 1.0f - alpha;
          if (termination > 0.0f && T < termination) break;
        }
        inter[at] = vec4(color, 1.0f - T);
        interDepth[at] = depth;
      }
    }
    samples.fetch_add(classified, std::memory_order_relaxed);
  });

  // Warp: each final pixel's ray crosses slice 0 at (u0, v0); the intermediate
  // image holds base positions u0 = u - origin.
  ShearWarpImage out;
  out.samples = samples.load();
  out.width = view.width;
  out.height = view.height;
  out.color.assign(size_t(view.width) * size_t(view.height), vec3(0.0f));
  out.alpha.assign(out.color.size(), 0.0f);
  out.depth.assign(out.color.size(), INFINITY);
  const Frame f = frameOf(view);
  const vec3 half = 0.5f * g.extent();
  const float kDir = dIndex[s.axis];
  for (int y = 0; y < view.height; ++y) {
    for (int x = 0; x < view.width; ++x) {
      const vec3 P = view.center + (float(x) + 0.5f - 0.5f * float(view.width)) * view.pixelSize * f.right +
                     (0.5f * float(view.height) - float(y) - 0.5f) * view.pixelSize * f.up;
      const vec3 pIndex = (P + half) / g.spacing();
      const float t0 = -pIndex[s.axis] / kDir;
      const vec3 q = pIndex + t0 * dIndex;
      const float uf = q[ax.y] + float(s.origin.x), vf = q[ax.z] + float(s.origin.y);
      const int u0 = int(std::floor(uf)), v0 = int(std::floor(vf));
      if (u0 < 0 || v0 < 0 || u0 + 1 >= s.width || v0 + 1 >= s.height) continue;
      const float fu = uf - float(u0), fv = vf - float(v0);
      auto I = [&](int du, int dv) { return inter[size_t(v0 + dv) * size_t(s.width) + size_t(u0 + du)]; };
      const vec4 c = glm::mix(glm::mix(I(0, 0), I(1, 0), fu), glm::mix(I(0, 1), I(1, 1), fu), fv);
      const size_t i = size_t(y) * size_t(view.width) + size_t(x);
      out.color[i] = vec3(c);
      out.alpha[i] = c.a;
      float dmin = INFINITY;  // nearest first hit among the four: conservative for compositing
      for (int dv = 0; dv < 2; ++dv)
        for (int du = 0; du < 2; ++du) dmin = std::min(dmin, interDepth[size_t(v0 + dv) * size_t(s.width) + size_t(u0 + du)]);
      if (std::isfinite(dmin)) {
        // Slice index -> distance along the view from the image plane through P.
        vec3 hit = pIndex + ((dmin - pIndex[s.axis]) / kDir) * dIndex;
        out.depth[i] = glm::dot((hit * g.spacing() - half) - P, view.direction);
      }
    }
  }
  return out;
}

ShearWarpImage BinaryShearWarp::rayCast(const OrthoView& view, ShearWarpShading shading) const {
  const VolumeGrid& g = *grid_;
  const vec3 dIndex = view.direction / g.spacing();
  const Shear s = shearFor(dIndex);
  const glm::ivec3 ax = axes(s.axis);
  const int K = dims(ax.x), A = dims(ax.y), B = dims(ax.z);
  const float sliceLength = g.spacing()[s.axis] / std::abs(view.direction[s.axis]) / unitDistance_;
  ShearWarpImage out;
  out.width = view.width;
  out.height = view.height;
  out.color.assign(size_t(view.width) * size_t(view.height), vec3(0.0f));
  out.alpha.assign(out.color.size(), 0.0f);
  out.depth.assign(out.color.size(), INFINITY);
  const Frame f = frameOf(view);
  const vec3 half = 0.5f * g.extent();
  parallelFor(0, view.height, 1, [&](IndexRange rows) {
    for (int y = rows.begin(); y != rows.end(); ++y) {
      for (int x = 0; x < view.width; ++x) {
        const vec3 P = view.center + (float(x) + 0.5f - 0.5f * float(view.width)) * view.pixelSize * f.right +
                       (0.5f * float(view.height) - float(y) - 0.5f) * view.pixelSize * f.up;
        const vec3 pIndex = (P + half) / g.spacing();
        const vec3 q = pIndex + (-pIndex[s.axis] / dIndex[s.axis]) * dIndex;
        vec3 color(0.0f);
        float T = 1.0f;
        for (int n = 0; n < K; ++n) {
          const int k = s.frontIsLow ? n : K - 1 - n;
          const float a = q[ax.y] + float(k) * s.rate.x, b = q[ax.z] + float(k) * s.rate.y;
          if (a < 0.0f || b < 0.0f || a >= float(A - 1) || b >= float(B - 1)) continue;
          const int ia = int(a), ib = int(b);
          const float fa = a - float(ia), fb = b - float(ib);
          const float value = glm::mix(glm::mix(voxel(g, ax, ia, ib, k), voxel(g, ax, ia + 1, ib, k), fa),
                                       glm::mix(voxel(g, ax, ia, ib + 1, k), voxel(g, ax, ia + 1, ib + 1, k), fa), fb);
          vec3 c;
          const float alpha = classify(value, sliceLength, c);
          if (alpha <= 0.0f) continue;
          if (shading == ShearWarpShading::FirstHitShaded) {
            color = c * shade(ax, k, a, b, dIndex);
            T = 0.0f;
            break;
          }
          color += T * alpha * c;
          T *= 1.0f - alpha;
        }
        const size_t i = size_t(y) * size_t(view.width) + size_t(x);
        out.color[i] = color;
        out.alpha[i] = 1.0f - T;
      }
    }
  });
  return out;
}

}  // namespace nimbus
