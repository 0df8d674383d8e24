#include "nimbus/terrain/fog_medium.h"

#include <algorithm>
#include <chrono>

namespace nimbus {

namespace {

// Which side of the plane through a, b, c the point p is on (sign of the volume).
double side(const vec3& a, const vec3& b, const vec3& c, const vec3& p) {
  const dvec3 A(a), B(b), C(c), P(p);
  return glm::dot(glm::cross(B - A, C - A), P - A);
}

}  // namespace

void fogPrismTetrahedra(const FogPrism& prism, const vec3& offset, float topScalar, const vec3& eyeWorld,
                        std::vector<Tetrahedron>& out) {
  int order[3] = {0, 1, 2};
  std::sort(order, order + 3, [&](int x, int y) { return prism.sample[x] < prism.sample[y]; });
  TetVertex bottom[3], top[3];
  for (int k = 0; k < 3; ++k) {
    const int v = order[k];
    bottom[k] = TetVertex{prism.bottom[v] + offset, 1.0f, 1.0f};
    top[k] = TetVertex{prism.bottom[v] + offset + vec3(0.0f, prism.thickness[v], 0.0f), topScalar, 1.0f};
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
  out.clear();
  out.reserve(data_.prisms.size() * 3);
  for (const FogPrism& p : data_.prisms) fogPrismTetrahedra(p, data_.worldOffset, data_.topScalar, eyeWorld, out);
  std::reverse(out.begin(), out.end());  // front to back
}

void FogMedium::prepare(const CameraView& view, const float* surfaceDepth) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<Tetrahedron>& tets = storage_->tetrahedra;
  tetrahedra(view.position, tets);
  buildMs_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  stats_ = projectTetrahedra(view, tets, *data_.table, surfaceDepth, storage_->buffer,
                             data_.render == FogRender::Projected ? data_.terminationTransmittance : 0.0f,
                             &storage_->scratch,
                             data_.render == FogRender::Emissive ? ProjectionBlend::Emissive
                                                                 : ProjectionBlend::FrontToBack);
}

void FogMedium::report(Profiler& profiler) const {
  profiler.counter("fog/prisms", double(data_.prisms.size()));
  profiler.counter("fog/tetrahedra", double(stats_.tetrahedra));
  profiler.counter("fog/fragments", double(stats_.fragments));
  profiler.counter("fog/tetrahedraBuildMs", buildMs_);
  profiler.counter("fog/projectionSetupMs", stats_.setupMilliseconds);
  profiler.counter("fog/projectionRasterMs", stats_.rasterMilliseconds);
}

void FogMedium::segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  storage_->buffer.segment(ray, tMin, tMax, data_.lightScale, out);
}

}  // namespace nimbus
