#include "nimbus/volumes/visible_iso.h"

#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {
glm::ivec3 axesOf(int c) { return glm::ivec3(c, (c + 1) % 3, (c + 2) % 3); }
}  // namespace

ViewRegion VisibleIsoSurface::regionOf(const vec3& d, bool twentyFour) {
  ViewRegion r;
  const vec3 a = glm::abs(d);
  r.axis = a.x >= a.y && a.x >= a.z ? 0 : (a.y >= a.z ? 1 : 2);
  r.positive = d[r.axis] > 0.0f;
  if (twentyFour) {
    const glm::ivec3 ax = axesOf(r.axis);
    // Along the view, slice by slice, the minor coordinates move by d_minor / |d_c|.
    r.signA = d[ax.y] >= 0.0f ? 1 : -1;
    r.signB = d[ax.z] >= 0.0f ? 1 : -1;
  }
  return r;
}

VisibleIsoSurface::VisibleIsoSurface(std::shared_ptr<const VolumeGrid> grid, float threshold, bool twentyFour,
                                     GradientEstimator estimator)
    : grid_(std::move(grid)), threshold_(threshold) {
  const VolumeGrid& g = *grid_;
  std::vector<uint8_t> seg(g.voxelCount());
  for (size_t i = 0; i < seg.size(); ++i) {
    seg[i] = g.values()[i] > threshold ? 1 : 0;
    segmented_ += seg[i];
  }
  const auto gradients = computeGradients(g, estimator);
  for (int c = 0; c < 3; ++c)
    for (bool positive : {true, false}) {
      if (twentyFour) {
        for (int sa : {-1, 1})
          for (int sb : {-1, 1}) regions_.push_back(ViewRegion{c, positive, sa, sb});
      } else {
        regions_.push_back(ViewRegion{c, positive, 0, 0});
      }
    }
  extracted_.resize(regions_.size());
  parallelFor(0, int(regions_.size()), 1, [&](IndexRange r) {
    for (int i = r.begin(); i != r.end(); ++i) extract(regions_[size_t(i)], seg, *gradients);
  });
  // The reference: every segmented voxel, per axis.
  for (int c = 0; c < 3; ++c) {
    const glm::ivec3 ax = axesOf(c);
    const glm::ivec3 n = g.dims();
    for (int k = 0; k < n[ax.x]; ++k)
      for (int b = 0; b < n[ax.z]; ++b)
        for (int a = 0; a < n[ax.y]; ++a) {
          glm::ivec3 p;
          p[ax.x] = k;
          p[ax.y] = a;
          p[ax.z] = b;
          const size_t idx = g.index(p.x, p.y, p.z);
          if (!seg[idx]) continue;
          vec3 nrm = gradients->at(idx) / g.spacing();
          const float l = glm::length(nrm);
          all_[c].push_back(Voxel{uint16_t(a), uint16_t(b), uint16_t(k), l > 0 ? nrm / l : vec3(0, 0, 1)});
        }
  }
}

void VisibleIsoSurface::extract(const ViewRegion& r, const std::vector<uint8_t>& seg, const GradientVolume& grads) {
  const VolumeGrid& g = *grid_;
  const glm::ivec3 ax = axesOf(r.axis);
  const int K = g.dims()[ax.x], A = g.dims()[ax.y], B = g.dims()[ax.z];
  auto idx = [&](int a, int b, int k) {
    glm::ivec3 p;
    p[ax.x] = r.positive ? k : K - 1 - k;  // k counts from the front
    p[ax.y] = a;
    p[ax.z] = b;
    return g.index(p.x, p.y, p.z);
  };
  // Predecessor offsets in the previous (nearer) slice.
  const int a0 = r.signA > 0 ? -1 : (r.signA < 0 ? 0 : -1), a1 = r.signA > 0 ? 0 : 1;
  const int b0 = r.signB > 0 ? -1 : (r.signB < 0 ? 0 : -1), b1 = r.signB > 0 ? 0 : 1;
  std::vector<uint8_t> prev(size_t(A) * size_t(B), 1), cur(prev.size(), 0);
  std::vector<uint8_t> prevSeg(prev.size(), 0);
  Extracted& out = extracted_[size_t(&r - regions_.data())];
  out.region = r;
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b)
      for (int a = 0; a < A; ++a) {
        bool visible = k == 0;
        for (int db = b0; db <= b1 && !visible; ++db)
          for (int da = a0; da <= a1 && !visible; ++da) {
            const int pa = a + da, pb = b + db;
            if (pa < 0 || pb < 0 || pa >= A || pb >= B) continue;
            const size_t q = size_t(pb) * size_t(A) + size_t(pa);
            visible = prev[q] && !prevSeg[q];
          }
        cur[size_t(b) * size_t(A) + size_t(a)] = visible;
      }
    for (int b = 0; b < B; ++b)
      for (int a = 0; a < A; ++a) {
        const size_t i = idx(a, b, k);
        const size_t q = size_t(b) * size_t(A) + size_t(a);
        if (cur[q] && seg[i]) {
          vec3 nrm = grads.at(i) / g.spacing();
          const float l = glm::length(nrm);
          const int slice = r.positive ? k : K - 1 - k;
          out.voxels.push_back(Voxel{uint16_t(a), uint16_t(b), uint16_t(slice), l > 0 ? nrm / l : vec3(0, 0, 1)});
        }
        prevSeg[q] = seg[i];
      }
    std::swap(prev, cur);
  }
}

size_t VisibleIsoSurface::extractedCount(const ViewRegion& r) const {
  for (const Extracted& e : extracted_)
    if (e.region == r) return e.voxels.size();
  return 0;
}

ShearWarpImage VisibleIsoSurface::render(const OrthoView& view, const std::vector<CuttingPlane>& planes,
                                         float roiThreshold, bool allVoxels) const {
  const VolumeGrid& g = *grid_;
  const vec3 dIndex = view.direction / g.spacing();
  const bool twentyFour = regions_.size() == 24;
  const ViewRegion region = regionOf(dIndex, twentyFour);
  const glm::ivec3 ax = axesOf(region.axis);
  const int K = g.dims()[ax.x], A = g.dims()[ax.y], B = g.dims()[ax.z];
  const vec2 rate(dIndex[ax.y] / dIndex[ax.x], dIndex[ax.z] / dIndex[ax.x]);
  const glm::ivec2 origin(K - 1);
  const int width = A + 2 * (K - 1), height = B + 2 * (K - 1);
  auto offset = [&](int k) { return glm::ivec2(int(std::floor(float(k) * rate.x)), int(std::floor(float(k) * rate.y))); };
  const vec3 half = 0.5f * g.extent();
  auto volumePos = [&](int a, int b, int k) {
    vec3 p;
    p[ax.x] = float(k);
    p[ax.y] = float(a);
    p[ax.z] = float(b);
    return p * g.spacing() - half;
  };
  auto cut = [&](const vec3& p) {
    for (const CuttingPlane& c : planes)
      if (glm::dot(glm::normalize(c.normal), p) > c.offset) return true;
    return false;
  };
  const std::vector<Voxel>* voxels = &all_[region.axis];
  if (!allVoxels)
    for (const Extracted& e : extracted_)
      if (e.region == region) voxels = &e.voxels;

  // The cut faces: per plane, the standard digital plane |n.p - d| <= sum|n_i s_i| / 2,
  // which no 26-connected discrete ray can cross unseen (a one-voxel-thick
  // plane would leave holes for oblique cuts), kept where the data is inside
  // the region of interest and not cut away by another plane.
  struct Face {
    int a, b, k;
    float grey;
  };
  std::vector<Face> faces;
  for (const CuttingPlane& c : planes) {
    const vec3 n = glm::normalize(c.normal);
    const vec3 ns = glm::abs(n * g.spacing());
    const float halfThickness = 0.5f * (ns.x + ns.y + ns.z);
    const int m = ns.x >= ns.y && ns.x >= ns.z ? 0 : (ns.y >= ns.z ? 1 : 2);
    const int p1 = (m + 1) % 3, p2 = (m + 2) % 3;
    const int reach = int(std::ceil(halfThickness / ns[m])) + 1;
    for (int j = 0; j < g.dims()[p2]; ++j)
      for (int i = 0; i < g.dims()[p1]; ++i) {
        // Where n . (index * spacing - half) = offset along m for this column.
        vec3 idx(0.0f);
        idx[p1] = float(i);
        idx[p2] = float(j);
        const vec3 pv = idx * g.spacing() - half;
        const float rest = c.offset - (n[p1] * pv[p1] + n[p2] * pv[p2]);
        const int centre = int(std::lround((rest / n[m] + half[m]) / g.spacing()[m]));
        for (int km = centre - reach; km <= centre + reach; ++km) {
          if (km < 0 || km >= g.dims()[m]) continue;
          glm::ivec3 vi;
          vi[m] = km;
          vi[p1] = i;
          vi[p2] = j;
          const vec3 pos = vec3(vi) * g.spacing() - half;
          if (std::abs(glm::dot(n, pos) - c.offset) > halfThickness) continue;
          const float value = g.at(vi.x, vi.y, vi.z);
          if (value <= roiThreshold) continue;
          bool other = false;
          for (const CuttingPlane& o : planes)
            if (&o != &c && glm::dot(glm::normalize(o.normal), pos) > o.offset) other = true;
          if (other) continue;
          faces.push_back(Face{vi[ax.y], vi[ax.z], vi[ax.x], (value - g.minValue()) / (g.maxValue() - g.minValue() + 1e-30f)});
        }
      }
  }

  // Paint slices back to front (later writes win), voxels and faces alike.
  std::vector<vec3> inter(size_t(width) * size_t(height), vec3(0.0f));
  std::vector<float> interAlpha(inter.size(), 0.0f), interDepth(inter.size(), INFINITY);
  std::vector<std::vector<const Voxel*>> bySlice(static_cast<size_t>(K));
  for (const Voxel& v : *voxels) bySlice[v.k].push_back(&v);
  std::vector<std::vector<const Face*>> facesBySlice(static_cast<size_t>(K));
  for (const Face& f : faces) facesBySlice[size_t(f.k)].push_back(&f);
  const vec3 toViewer = -view.direction;
  for (int n = 0; n < K; ++n) {
    const int k = region.positive ? K - 1 - n : n;  // back first
    const glm::ivec2 shift = origin - offset(k);
    for (const Voxel* v : bySlice[size_t(k)]) {
      const vec3 p = volumePos(v->a, v->b, k);
      if (!planes.empty() && cut(p)) continue;
      const size_t at = size_t(v->b + shift.y) * size_t(width) + size_t(v->a + shift.x);
      inter[at] = vec3(0.15f + 0.85f * std::abs(glm::dot(v->normal, toViewer)));  // headlight Lambert
      interAlpha[at] = 1.0f;
      interDepth[at] = float(k);
    }
    for (const Face* f : facesBySlice[size_t(k)]) {
      const size_t at = size_t(f->b + shift.y) * size_t(width) + size_t(f->a + shift.x);
      inter[at] = vec3(0.8f, 0.65f, 0.5f) * f->grey;  // the cut shows the data, tinted
      interAlpha[at] = 1.0f;
      interDepth[at] = float(k);
    }
  }

  // Warp (nearest neighbour: each voxel is one pixel of the intermediate image).
  ShearWarpImage out;
  out.width = view.width;
  out.height = view.height;
  out.color.assign(size_t(view.width) * size_t(view.height), vec3(0.0f));
  out.alpha.assign(out.color.size(), 0.0f);
  out.depth.assign(out.color.size(), INFINITY);
  const vec3 right = glm::normalize(glm::cross(view.direction, view.up));
  const vec3 up = glm::cross(right, view.direction);
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const vec3 P = view.center + (float(x) + 0.5f - 0.5f * float(view.width)) * view.pixelSize * right +
                     (0.5f * float(view.height) - float(y) - 0.5f) * view.pixelSize * up;
      const vec3 pIndex = (P + half) / g.spacing();
      const vec3 q = pIndex + (-pIndex[ax.x] / dIndex[ax.x]) * dIndex;
      const int u = int(std::floor(q[ax.y] + 0.5f)) + origin.x, v = int(std::floor(q[ax.z] + 0.5f)) + origin.y;
      if (u < 0 || v < 0 || u >= width || v >= height) continue;
      const size_t at = size_t(v) * size_t(width) + size_t(u);
      const size_t i = size_t(y) * size_t(view.width) + size_t(x);
      out.color[i] = inter[at];
      out.alpha[i] = interAlpha[at];
      if (std::isfinite(interDepth[at])) {
        const vec3 hit = pIndex + ((interDepth[at] - pIndex[ax.x]) / dIndex[ax.x]) * dIndex;
        out.depth[i] = glm::dot((hit * g.spacing() - half) - P, view.direction);
      }
    }
  return out;
}

}  // namespace nimbus
