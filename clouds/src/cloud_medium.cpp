#include "nimbus/clouds/cloud_medium.h"

#include <algorithm>
#include <chrono>
#include <functional>

#include "nimbus/engine/hash.h"

namespace nimbus {

CloudMedium::CloudMedium(CloudFrameData data) : data_(std::move(data)) {
  storage_ = data_.storage ? data_.storage : std::make_shared<CloudProjectionStorage>();
  indexFromWorld_ = glm::inverse(data_.worldFromIndex);
  const glm::ivec3 dims = data_.field->dims();
  bounds_ = transformAabb(data_.worldFromIndex, Aabb{vec3(0.0f), vec3(dims - 1)});
}

std::string_view CloudMedium::kind() const {
  switch (data_.mode) {
    case CloudRenderMode::Projected: return "cloudProjected";
    case CloudRenderMode::RayCast: return "cloudRayCast";
    case CloudRenderMode::Reference: return "cloudReference";
  }
  return "cloud";
}

void CloudMedium::tetrahedra(const vec3& eyeWorld, std::vector<Tetrahedron>& out) const {
  gatherTetrahedra(eyeWorld, false, out);
}

void CloudMedium::gatherTetrahedra(const vec3& eyeWorld, bool frontToBack, std::vector<Tetrahedron>& out) const {
  out.clear();
  if (!data_.mesh) return;
  const vec3 eye = vec3(indexFromWorld_ * vec4(eyeWorld, 1.0f));
  const std::vector<CloudLeaf>& leaves = data_.mesh->leaves;
  storage_->runs.gather(int(leaves.size()), frontToBack, out,
                        [&](int i, std::vector<Tetrahedron>& run) { leafTetrahedra(leaves[size_t(i)], eye, run); });
}

void CloudMedium::leafTetrahedra(const CloudLeaf& leaf, const vec3& eye, std::vector<Tetrahedron>& out) const {
  const float size = float(1 << leaf.level);
  TetVertex v[8];
  float g[8];
  shadeCorners(leaf.min, 1 << leaf.level, leaf.g, g);
  for (int c = 0; c < 8; ++c) {
    const vec3 p = vec3(leaf.min) + size * vec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    v[c] = TetVertex{vec3(data_.worldFromIndex * vec4(p, 1.0f)), g[c], k(leaf.f[c])};
  }
  // Within the cube: corner tetrahedra behind the central one (the eye on
  // the central side of their shared face), the central one, the rest.
  const vec3 u = (eye - vec3(leaf.min)) / size;
  const int* owners = cube::cornerTetCorners(leaf.parity);
  const int* central = cube::centralCorners(leaf.parity);
  bool behind[4];
  for (int i = 0; i < 4; ++i) {
    const int c = owners[i];
    const float l1 = ((c & 1) ? 1.0f - u.x : u.x) + ((c & 2) ? 1.0f - u.y : u.y) + ((c & 4) ? 1.0f - u.z : u.z);
    behind[i] = l1 > 1.0f;
  }
  // The zero-opacity test per tetrahedron: k = 0 at its 4 vertices means
  // k = 0 inside, so it cannot absorb or emit.
  auto push = [&](int a, int b, int c, int e) {
    if (data_.zeroOpacityTest && v[a].k == 0.0f && v[b].k == 0.0f && v[c].k == 0.0f && v[e].k == 0.0f) return;
    out.push_back(Tetrahedron{{v[a], v[b], v[c], v[e]}});
  };
  auto cornerTet = [&](int i) {
    int idx[4];
    cube::cornerTet(owners[i], idx);
    push(idx[0], idx[1], idx[2], idx[3]);
  };
  for (int i = 0; i < 4; ++i)
    if (behind[i]) cornerTet(i);
  push(central[0], central[1], central[2], central[3]);
  for (int i = 0; i < 4; ++i)
    if (!behind[i]) cornerTet(i);
}

void CloudMedium::shadeCorners(const glm::ivec3& mn, int size, const float in[8], float out[8]) const {
  for (int c = 0; c < 8; ++c) out[c] = in[c];
  if (!sun_) return;
  for (int c = 0; c < 8; ++c) {
    const vec3 p = vec3(mn) + float(size) * vec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    const float seen = sun_->visibility(vec3(data_.worldFromIndex * vec4(p, 1.0f)), this);
    out[c] = data_.ambient + (in[c] - data_.ambient) * seen;
  }
}

void CloudMedium::prepare(const CameraView& view, const float* surfaceDepth,
                          const std::shared_ptr<const SunVisibility>& sun) {
  sun_ = sun && sun->mayShadow(bounds_, this) ? sun : nullptr;
  if (data_.mode != CloudRenderMode::Projected) return;
  std::vector<Tetrahedron>& tets = storage_->tetrahedra;
  const auto start = std::chrono::steady_clock::now();
  gatherTetrahedra(view.position, true, tets);  // front to back, for early termination
  sunMs_ = sun_ ? std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() : 0.0;
  stats_ = projectTetrahedra(data_.resolution, view, tets, *data_.table, surfaceDepth, storage_->buffer,
                             data_.terminationTransmittance, &storage_->scratch, ProjectionBlend::FrontToBack, nullptr);
}

void CloudMedium::report(Profiler& profiler) const {
  if (data_.mode != CloudRenderMode::Projected) return;
  profiler.counter("clouds/projectedTetrahedra", double(stats_.tetrahedra));
  profiler.counter("clouds/nearPlaneClipped", double(stats_.clipped));
  profiler.counter("clouds/fragments", double(stats_.fragments));
  profiler.counter("clouds/terminatedFragments", double(stats_.terminated));
  profiler.counter("clouds/occludedTriangles", double(stats_.occludedTriangles));
  profiler.counter("clouds/projectionSetupMs", stats_.setupMilliseconds);
  profiler.counter("clouds/projectionRasterMs", stats_.rasterMilliseconds);
  if (data_.resolution != ProjectionResolution::Full)
    profiler.counter("clouds/upsampleMisses", double(upsampleMisses_.load(std::memory_order_relaxed)));
  if (sun_) profiler.counter("clouds/shadowedTetrahedraMs", sunMs_);
}

template <class Emit>
void CloudMedium::crossCell(const glm::ivec3& mn, int size, int parity, const float* f, const float* g, const vec3& o,
                            const vec3& d, float t0, float t1, Emit&& emit) const {
  const float inv = 1.0f / float(size);
  const vec3 uo = (o - vec3(mn)) * inv, ud = d * inv;
  // The length scale is a vertex attribute interpolated linearly, as in the
  // projected tetrahedra (not k of the interpolated density).
  float kc[8];
  for (int c = 0; c < 8; ++c) kc[c] = k(f[c]);
  cube::Piece pieces[5];
  const int n = cube::splitRay(parity, uo, ud, t0, t1, pieces);
  for (int i = 0; i < n; ++i) {
    const vec3 ua = glm::clamp(uo + pieces[i].t0 * ud, vec3(0.0f), vec3(1.0f));
    const vec3 ub = glm::clamp(uo + pieces[i].t1 * ud, vec3(0.0f), vec3(1.0f));
    const float ga = cube::evaluate(g, parity, ua), gb = cube::evaluate(g, parity, ub);
    const float ka = cube::evaluate(kc, parity, ua), kb = cube::evaluate(kc, parity, ub);
    const float length = (pieces[i].t1 - pieces[i].t0) * 0.5f * (ka + kb);
    if (!(length > 0.0f)) continue;
    const PreintegratedSample s = data_.table->lookup(ga, gb, length);
    emit(MediumSegment{pieces[i].t0, pieces[i].t1, s.opticalDepth, s.color * data_.lightScale});
  }
}

void CloudMedium::segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  if (data_.mode == CloudRenderMode::Projected && ray.primary()) {
    if (ray.alone) {
      if (storage_->buffer.segment(ray, tMin, tMax, data_.lightScale, out, &bounds_)) return;
      // A reduced buffer saw no surface like this pixel's (a silhouette): crossed, below.
      upsampleMisses_.fetch_add(1, std::memory_order_relaxed);
    } else {
      // Another medium overlaps the cloud along this ray: the same mesh,
      // crossed exactly, one segment per tetrahedron (below), as for rays
      // that are not the camera's (sun shadows).
      exactRays_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  // Ray integration in index space (affine: t stays in metres).
  const vec3 o = vec3(indexFromWorld_ * vec4(ray.ray.origin, 1.0f));
  const vec3 d = mat3(indexFromWorld_) * ray.ray.direction;
  const CloudField& field = *data_.field;
  double T = 1.0, depth = 0.0;
  dvec3 C(0.0);
  float first = -1.0f, last = 0.0f;
  bool done = false;  // early termination: what lies behind gets less than the cut
  const double cut = double(data_.terminationTransmittance);
  auto emit = [&](const MediumSegment& s) {
    if (ray.alone) {
      if (first < 0.0f) first = s.tNear;
      last = s.tFar;
      C += T * dvec3(s.radiance);
      depth += s.opticalDepth;
    } else {
      out.push_back(s);
    }
    T *= std::exp(-double(s.opticalDepth));
    done = T < cut;
  };
  if (data_.mode == CloudRenderMode::Reference || !ray.primary()) {
    // Every lattice cell along the ray (3D DDA), with the true values.
    float t0, t1;
    if (!intersectAabb(Ray{o, d}, Aabb{vec3(0.0f), vec3(field.dims() - 1)}, tMin, tMax, t0, t1)) return;
    glm::ivec3 cell = glm::clamp(glm::ivec3(glm::floor(o + t0 * d)), glm::ivec3(0), field.dims() - 2);
    glm::ivec3 step;
    vec3 tNext, tDelta;
    for (int a = 0; a < 3; ++a) {
      step[a] = d[a] > 0.0f ? 1 : (d[a] < 0.0f ? -1 : 0);
      tNext[a] = step[a] > 0 ? (float(cell[a] + 1) - o[a]) / d[a] : step[a] < 0 ? (float(cell[a]) - o[a]) / d[a] : INFINITY;
      tDelta[a] = step[a] != 0 ? 1.0f / std::abs(d[a]) : INFINITY;
    }
    float t = t0;
    while (t < t1 && !done) {
      const int axis = tNext.x < tNext.y ? (tNext.x < tNext.z ? 0 : 2) : (tNext.y < tNext.z ? 1 : 2);
      const float tExit = std::min(tNext[axis], t1);
      float f[8], g[8];
      bool any = false;
      for (int c = 0; c < 8; ++c) {
        const size_t i = field.index(cell + glm::ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1));
        f[c] = field.density()[i];
        g[c] = field.light()[i];
        any = any || f[c] > data_.zeroDensity || !data_.zeroOpacityTest;
      }
      if (any && tExit > t) {
        float lit[8];
        if (ray.primary()) shadeCorners(cell, 1, g, lit);
        crossCell(cell, 1, (cell.x + cell.y + cell.z) & 1, f, ray.primary() ? lit : g, o, d, t, tExit, emit);
      }
      cell[axis] += step[axis];
      if (cell[axis] < 0 || cell[axis] > field.dims()[axis] - 2) break;
      t = tExit;
      tNext[axis] += tDelta[axis];
    }
  } else {
    // The frame's mesh, front to back: roots and children sorted by entry.
    if (!data_.mesh) return;
    const CloudMesh& mesh = *data_.mesh;
    struct Hit {
      int32_t node;
      float t0, t1;
    };
    auto boxOf = [&](const CloudMesh::Node& n) {
      return Aabb{vec3(n.min), vec3(n.min) + float(1 << n.level)};
    };
    std::function<void(int32_t, float, float)> visit = [&](int32_t index, float ta, float tb) {
      if (done) return;
      const CloudMesh::Node& node = mesh.nodes[size_t(index)];
      if (node.leaf >= 0) {
        const CloudLeaf& leaf = mesh.leaves[size_t(node.leaf)];
        float lit[8];
        shadeCorners(leaf.min, 1 << leaf.level, leaf.g, lit);
        crossCell(leaf.min, 1 << leaf.level, leaf.parity, leaf.f, lit, o, d, ta, tb, emit);
        return;
      }
      Hit hits[8];
      int n = 0;
      for (int32_t c : node.child) {
        if (c < 0) continue;
        float a, b;
        if (intersectAabb(Ray{o, d}, boxOf(mesh.nodes[size_t(c)]), ta, tb, a, b) && b > a) hits[n++] = Hit{c, a, b};
      }
      for (int i = 1; i < n; ++i)  // at most 8: insertion sort by entry
        for (int j = i; j > 0 && hits[j].t0 < hits[j - 1].t0; --j) std::swap(hits[j], hits[j - 1]);
      for (int i = 0; i < n; ++i) visit(hits[i].node, hits[i].t0, hits[i].t1);
    };
    std::vector<Hit> roots;
    for (int32_t r : mesh.roots) {
      float a, b;
      if (intersectAabb(Ray{o, d}, boxOf(mesh.nodes[size_t(r)]), tMin, tMax, a, b) && b > a) roots.push_back(Hit{r, a, b});
    }
    std::sort(roots.begin(), roots.end(), [](const Hit& x, const Hit& y) { return x.t0 < y.t0; });
    for (const Hit& h : roots) visit(h.node, h.t0, h.t1);
  }
  if (ray.alone && first >= 0.0f)
    out.push_back(MediumSegment{first, last, float(std::min(depth, 1.0e30)), vec3(C)});
}

ShadowIdentity CloudMedium::shadowIdentity() const {
  return ShadowIdentity{data_.field, Hasher()
                                         .add(data_.field->version())
                                         .add(data_.worldFromIndex)
                                         .add(data_.zeroDensity)
                                         .add(data_.densityScale)
                                         .add(data_.zeroOpacityTest)
                                         .add(data_.table.get())
                                         .value |
                                         1};
}

}  // namespace nimbus
