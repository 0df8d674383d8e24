// Tetrahedra of the cloud C-LOD (paper 004): the 5-tetrahedron cube
// decomposition, ray-tetrahedron crossing, volumetric clipping, and the
// software projected-tetrahedra rasteriser against exact ray integration.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/media/tetrahedra.h"
#include "nimbus/media/transfer_function.h"

namespace nimbus {
namespace {

vec3 corner(int c) { return vec3(float(c & 1), float((c >> 1) & 1), float((c >> 2) & 1)); }

float tetVolume(const vec3& a, const vec3& b, const vec3& c, const vec3& d) {
  return std::abs(glm::dot(b - a, glm::cross(c - a, d - a))) / 6.0f;
}
float tetVolume(const Tetrahedron& t) {
  return tetVolume(t.v[0].position, t.v[1].position, t.v[2].position, t.v[3].position);
}

// The 5 tetrahedra of a cube as corner indices: 4 corner ones, then the central one.
std::vector<std::array<int, 4>> cubeTets(int parity) {
  std::vector<std::array<int, 4>> out;
  for (int i = 0; i < 4; ++i) {
    int idx[4];
    cube::cornerTet(cube::cornerTetCorners(parity)[i], idx);
    out.push_back({idx[0], idx[1], idx[2], idx[3]});
  }
  const int* c = cube::centralCorners(parity);
  out.push_back({c[0], c[1], c[2], c[3]});
  return out;
}

// Barycentric coordinates of p in tetrahedron (a, b, c, d).
glm::vec4 barycentric(const vec3& p, const vec3& a, const vec3& b, const vec3& c, const vec3& d) {
  const mat3 m(b - a, c - a, d - a);
  const vec3 l = glm::inverse(m) * (p - a);
  return glm::vec4(1.0f - l.x - l.y - l.z, l.x, l.y, l.z);
}

TEST(CubeDecomposition, FiveVolumesSumToTheCell) {
  for (int parity = 0; parity < 2; ++parity) {
    float sum = 0.0f;
    const auto tets = cubeTets(parity);
    for (size_t i = 0; i < tets.size(); ++i) {
      const auto& t = tets[i];
      const float v = tetVolume(corner(t[0]), corner(t[1]), corner(t[2]), corner(t[3]));
      EXPECT_NEAR(v, i < 4 ? 1.0f / 6.0f : 1.0f / 3.0f, 1e-6f);
      sum += v;
    }
    EXPECT_NEAR(sum, 1.0f, 1e-6f) << "parity " << parity;
  }
}

TEST(CubeDecomposition, EveryPointLiesInExactlyOneTetrahedron) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int parity = 0; parity < 2; ++parity) {
    const auto tets = cubeTets(parity);
    for (int i = 0; i < 20000; ++i) {
      const vec3 p(u(rng), u(rng), u(rng));
      int inside = 0, which = -1;
      for (size_t t = 0; t < tets.size(); ++t) {
        const glm::vec4 b = barycentric(p, corner(tets[t][0]), corner(tets[t][1]), corner(tets[t][2]), corner(tets[t][3]));
        if (std::min({b.x, b.y, b.z, b.w}) > 1e-5f) {
          ++inside;
          which = int(t);
        }
        // Points on a shared face count for neither side: skip them.
      }
      bool onFace = false;
      for (const auto& t : tets) {
        const glm::vec4 b = barycentric(p, corner(t[0]), corner(t[1]), corner(t[2]), corner(t[3]));
        const float m = std::min({b.x, b.y, b.z, b.w});
        onFace = onFace || std::abs(m) <= 1e-5f;
      }
      if (onFace) continue;
      ASSERT_EQ(inside, 1) << "p = " << p.x << " " << p.y << " " << p.z;
      EXPECT_EQ(cube::tetOf(parity, p), which);
    }
  }
}

// Same-level neighbours have opposite parity and must cut their shared face
// along the same diagonal, or the mesh would not be conforming.
TEST(CubeDecomposition, SameLevelNeighboursShareFaceDiagonals) {
  auto diagonalsOnFace = [](int parity, const vec3& offset, int axis, int side) {
    std::set<std::pair<std::array<int, 3>, std::array<int, 3>>> out;
    for (const auto& t : cubeTets(parity))
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j) {
          const vec3 a = corner(t[i]), b = corner(t[j]);
          if (int(a[axis]) != side || int(b[axis]) != side) continue;
          if (glm::length(a - b) < 1.2f) continue;  // a cube edge, not a diagonal
          std::array<int, 3> pa, pb;
          for (int k = 0; k < 3; ++k) {
            pa[k] = int(a[k] + offset[k]);
            pb[k] = int(b[k] + offset[k]);
          }
          out.insert(std::minmax(pa, pb));
        }
    return out;
  };
  for (int parity = 0; parity < 2; ++parity)
    for (int axis = 0; axis < 3; ++axis) {
      vec3 offset(0.0f);
      offset[axis] = 1.0f;
      const auto mine = diagonalsOnFace(parity, vec3(0.0f), axis, 1);
      const auto theirs = diagonalsOnFace(1 - parity, offset, axis, 0);
      EXPECT_EQ(mine.size(), 1u);
      EXPECT_EQ(mine, theirs) << "parity " << parity << " axis " << axis;
    }
}

TEST(CubeDecomposition, EvaluateIsExactForLinearFieldsAndAtCorners) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.0f, 1.0f), w(-2.0f, 2.0f);
  for (int parity = 0; parity < 2; ++parity) {
    const vec3 g(w(rng), w(rng), w(rng));
    const float c0 = w(rng);
    float v[8], r[8];
    for (int c = 0; c < 8; ++c) {
      v[c] = c0 + glm::dot(g, corner(c));
      r[c] = w(rng);
    }
    for (int i = 0; i < 2000; ++i) {
      const vec3 p(u(rng), u(rng), u(rng));
      EXPECT_NEAR(cube::evaluate(v, parity, p), c0 + glm::dot(g, p), 1e-5f);
    }
    for (int c = 0; c < 8; ++c) EXPECT_NEAR(cube::evaluate(r, parity, corner(c)), r[c], 1e-5f);
  }
}

TEST(CubeDecomposition, SplitRayPiecesCoverTheSegmentInOrder) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-0.5f, 1.5f);
  for (int parity = 0; parity < 2; ++parity)
    for (int i = 0; i < 5000; ++i) {
      const vec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
      const vec3 d = b - a;
      float t0, t1;
      if (!intersectAabb(Ray{a, d}, Aabb{vec3(0.0f), vec3(1.0f)}, 0.0f, 1.0f, t0, t1) || !(t1 > t0)) continue;
      cube::Piece pieces[5];
      const int n = cube::splitRay(parity, a, d, t0, t1, pieces);
      ASSERT_GE(n, 1);
      EXPECT_FLOAT_EQ(pieces[0].t0, t0);
      EXPECT_FLOAT_EQ(pieces[n - 1].t1, t1);
      for (int k = 0; k < n; ++k) {
        EXPECT_LE(pieces[k].t0, pieces[k].t1);
        if (k > 0) {
          EXPECT_EQ(pieces[k].t0, pieces[k - 1].t1);
          EXPECT_NE(pieces[k].tet, pieces[k - 1].tet);
        }
        if (pieces[k].t1 - pieces[k].t0 > 1e-4f) {
          const vec3 mid = a + 0.5f * (pieces[k].t0 + pieces[k].t1) * d;
          EXPECT_EQ(cube::tetOf(parity, mid), pieces[k].tet);
        }
      }
    }
}

Tetrahedron randomTet(std::mt19937& rng, float scale = 1.0f) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f), s(0.0f, 1.0f);
  for (;;) {
    Tetrahedron t;
    for (TetVertex& v : t.v) v = TetVertex{scale * vec3(u(rng), u(rng), u(rng)), s(rng), 0.5f + s(rng)};
    if (tetVolume(t) > 0.02f * scale * scale * scale) return t;
  }
}

TEST(Tetrahedra, CrossingMatchesMarching) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  int hits = 0;
  for (int i = 0; i < 2000; ++i) {
    const Tetrahedron t = randomTet(rng);
    const vec3 o(u(rng) * 3.0f, u(rng) * 3.0f, 4.0f);
    const vec3 d = glm::normalize(vec3(u(rng) * 0.3f, u(rng) * 0.3f, -1.0f) - vec3(o.x, o.y, 0.0f) * 0.25f);
    TetCrossing c;
    const bool hit = crossTetrahedron(t, Ray{o, d}, 0.0f, 100.0f, c);
    // March the ray and count the samples inside.
    int inside = 0;
    float first = -1.0f, last = -1.0f;
    constexpr int kSteps = 40000;
    const float dt = 10.0f / kSteps;
    for (int k = 0; k < kSteps; ++k) {
      const float tt = (float(k) + 0.5f) * dt;
      const glm::vec4 b = barycentric(o + tt * d, t.v[0].position, t.v[1].position, t.v[2].position, t.v[3].position);
      if (std::min({b.x, b.y, b.z, b.w}) >= 0.0f) {
        ++inside;
        if (first < 0.0f) first = tt;
        last = tt;
      }
    }
    if (inside < 5) continue;  // grazing: too close to call
    ++hits;
    ASSERT_TRUE(hit);
    EXPECT_NEAR(c.tEnter, first, 2.0f * dt);
    EXPECT_NEAR(c.tExit, last, 2.0f * dt);
    auto attr = [&](float tt, float& s, float& k) {
      const glm::vec4 b = barycentric(o + tt * d, t.v[0].position, t.v[1].position, t.v[2].position, t.v[3].position);
      s = b.x * t.v[0].s + b.y * t.v[1].s + b.z * t.v[2].s + b.w * t.v[3].s;
      k = b.x * t.v[0].k + b.y * t.v[1].k + b.z * t.v[2].k + b.w * t.v[3].k;
    };
    float s, k;
    attr(c.tEnter, s, k);
    EXPECT_NEAR(c.sFront, s, 1e-3f);
    EXPECT_NEAR(c.kFront, k, 1e-3f);
    attr(c.tExit, s, k);
    EXPECT_NEAR(c.sBack, s, 1e-3f);
    EXPECT_NEAR(c.kBack, k, 1e-3f);
  }
  EXPECT_GT(hits, 200);
}

// Near-plane clipping (004 Sec. 4.3): the kept pieces fill exactly the part
// of the tetrahedron in front of the plane, and carry the linear attributes.
TEST(Tetrahedra, ClippingKeepsTheVolumeInFrontOfThePlane) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  int cases[4] = {0, 0, 0, 0};  // vertices in front: 0..3 (4 is trivial)
  for (int i = 0; i < 3000; ++i) {
    const Tetrahedron t = randomTet(rng);
    const vec3 n = glm::normalize(vec3(u(rng), u(rng), u(rng)));
    const float d = 0.5f * u(rng);
    std::vector<Tetrahedron> front, back;
    clipTetrahedron(t, n, d, front);
    clipTetrahedron(t, -n, -d, back);
    int in = 0;
    for (const TetVertex& v : t.v) in += glm::dot(n, v.position) >= d;
    if (in < 4) ++cases[in];
    if (in == 1) {
      EXPECT_EQ(front.size(), 1u);
    }
    if (in == 2 || in == 3) {
      EXPECT_EQ(front.size(), 3u);
    }
    float vf = 0.0f, vb = 0.0f;
    for (const Tetrahedron& p : front) {
      vf += tetVolume(p);
      for (const TetVertex& v : p.v) {
        EXPECT_GE(glm::dot(n, v.position) - d, -1e-4f);
        // Attributes follow the original's linear field.
        const glm::vec4 b = barycentric(v.position, t.v[0].position, t.v[1].position, t.v[2].position, t.v[3].position);
        EXPECT_NEAR(v.s, b.x * t.v[0].s + b.y * t.v[1].s + b.z * t.v[2].s + b.w * t.v[3].s, 1e-3f);
      }
    }
    for (const Tetrahedron& p : back) vb += tetVolume(p);
    EXPECT_NEAR(vf + vb, tetVolume(t), 1e-4f * std::max(1.0f, tetVolume(t)));
  }
  for (int k = 0; k < 4; ++k) EXPECT_GT(cases[k], 50) << k << " vertices in front";
}

// A table whose colour depends on s and opacity on length only.
PreintegrationTable3D testTable(double maxLength) {
  auto tf = TransferFunction::create({{0.0, vec3(1.0f, 0.2f, 0.1f)}, {1.0, vec3(0.1f, 0.4f, 1.0f)}}, {{0.0, 0.3}}, "test");
  PreintegrationParams p;
  p.resolution = 64;
  p.method = PreintegrationMethod::Exact;
  p.exactSubdivisions = 2;
  return PreintegrationTable3D::build(*tf, p, 256, maxLength);
}

CameraView testView(const vec3& eye, const vec3& target, int w, int h, float fovDegrees = 30.0f, float nearPlane = 0.01f) {
  CameraView v;
  v.position = eye;
  v.rotation = lookAtRotation(eye, target);
  v.verticalFovRadians = glm::radians(fovDegrees);
  v.nearPlane = nearPlane;
  v.farPlane = 1000.0f;
  v.width = w;
  v.height = h;
  return v;
}

// The exact answer of one pixel: every tetrahedron the centre ray crosses,
// back to front, with the same table.
void exactPixel(const CameraView& view, std::span<const Tetrahedron> tets, const PreintegrationTable3D& table, int x,
                int y, vec3& color, float& tau) {
  color = vec3(0.0f);
  tau = 0.0f;
  const Ray ray = view.ray(float(x) + 0.5f, float(y) + 0.5f);
  const float tMin = view.nearT(ray.direction);
  for (const Tetrahedron& t : tets) {
    TetCrossing c;
    if (!crossTetrahedron(t, ray, tMin, 1e9f, c)) continue;
    const PreintegratedSample s = table.lookup(c.sFront, c.sBack, (c.tExit - c.tEnter) * 0.5f * (c.kFront + c.kBack));
    color = s.color + std::exp(-s.opticalDepth) * color;
    tau += s.opticalDepth;
  }
}

// One small tetrahedron far away: the perspective error of screen-space
// interpolation vanishes, so PT must match the exact crossing per pixel.
TEST(ProjectedTetrahedra, SingleTetrahedronMatchesExactIntegration) {
  std::mt19937 rng(41);
  const PreintegrationTable3D table = testTable(4.0);
  double worst = 0.0;
  int covered = 0;
  for (int i = 0; i < 40; ++i) {
    const Tetrahedron t = randomTet(rng);
    const CameraView view = testView(vec3(3.0f, 5.0f, 600.0f), vec3(0.0f), 64, 64, 0.3f);
    ProjectionBuffer buffer;
    projectTetrahedra(view, std::span<const Tetrahedron>(&t, 1), table, nullptr, buffer);
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x) {
        vec3 c;
        float tau;
        exactPixel(view, std::span<const Tetrahedron>(&t, 1), table, x, y, c, tau);
        const size_t p = size_t(y) * 64 + size_t(x);
        const double e = std::abs(double(buffer.opticalDepth[p]) - double(tau));
        // Pixels whose centre ray grazes an edge may go either way.
        if (tau > 0.02f) {
          ++covered;
          worst = std::max(worst, e / double(tau));
          EXPECT_NEAR(buffer.color[p].x, c.x, 0.03f * std::max(c.x, 0.05f));
        }
      }
  }
  EXPECT_GT(covered, 2000);
  EXPECT_LT(worst, 0.03);
}

// A cube of 5 tetrahedra: the triangles of neighbouring tetrahedra tile the
// projection without gaps or double coverage (top-left fill rule), so the
// total optical depth is the exact one through the whole cube.
TEST(ProjectedTetrahedra, CubeIsCoveredWithoutGapsOrOverlaps) {
  const PreintegrationTable3D table = testTable(4.0);
  for (int parity = 0; parity < 2; ++parity) {
    std::vector<Tetrahedron> tets;
    for (const auto& idx : cubeTets(parity)) {
      Tetrahedron t;
      for (int k = 0; k < 4; ++k) t.v[k] = TetVertex{corner(idx[k]) - vec3(0.5f), 0.5f, 1.0f};
      tets.push_back(t);
    }
    const CameraView view = testView(vec3(90.0f, 140.0f, 400.0f), vec3(0.0f), 80, 80, 0.3f);
    ProjectionBuffer buffer;
    projectTetrahedra(view, tets, table, nullptr, buffer);
    int inside = 0;
    for (int y = 0; y < 80; ++y)
      for (int x = 0; x < 80; ++x) {
        const Ray ray = view.ray(float(x) + 0.5f, float(y) + 0.5f);
        float t0, t1;
        const bool hit = intersectAabb(ray, Aabb{vec3(-0.5f), vec3(0.5f)}, 0.0f, 1e9f, t0, t1) && t1 > t0;
        const size_t p = size_t(y) * 80 + size_t(x);
        if (!hit) {
          EXPECT_EQ(buffer.opticalDepth[p], 0.0f) << x << "," << y;
          continue;
        }
        if (t1 - t0 < 0.05f) continue;  // grazing the silhouette
        ++inside;
        const float expected = table.lookup(0.5f, 0.5f, t1 - t0).opticalDepth;
        EXPECT_NEAR(buffer.opticalDepth[p], expected, 0.02f * expected) << x << "," << y << " parity " << parity;
      }
    EXPECT_GT(inside, 1000);
  }
}


// Front to back with a termination threshold, a triangle whose box holds
// only pixels already opaque is skipped whole: the same buffer, bit for
// bit, as taking its every fragment through the per-fragment test. A block
// of 4 x 4 x 10 cubes (50 tetrahedra a column) turns opaque after about 6
// layers, so most of the back layers' triangles are skipped.
TEST(ProjectedTetrahedra, OccludedTrianglesAreSkippedWithTheSameImage) {
  const PreintegrationTable3D table = testTable(4.0);
  std::vector<Tetrahedron> tets;
  for (int layer = 0; layer < 10; ++layer)  // the nearest layer first
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i) {
        const vec3 origin(2.0f * float(i) - 4.0f, 2.0f * float(j) - 4.0f, 8.0f - 2.0f * float(layer));
        for (const auto& idx : cubeTets((i + j + layer) & 1)) {
          Tetrahedron t;
          for (int k = 0; k < 4; ++k) t.v[k] = TetVertex{origin + 2.0f * corner(idx[k]), 0.5f, 1.0f};
          tets.push_back(t);
        }
      }
  const CameraView view = testView(vec3(0.3f, 0.2f, 60.0f), vec3(0.0f), 64, 64, 12.0f);
  const float cut = 1.0f / 64.0f;
  ProjectionBuffer skipping, every;
  ProjectionScratch withSkip, without;
  without.setSkipOccludedTriangles(false);
  const ProjectionStats a = projectTetrahedra(view, tets, table, nullptr, skipping, cut, &withSkip);
  const ProjectionStats b = projectTetrahedra(view, tets, table, nullptr, every, cut, &without);
  ASSERT_EQ(skipping.color.size(), every.color.size());
  for (size_t p = 0; p < every.color.size(); ++p) {
    ASSERT_EQ(skipping.color[p], every.color[p]) << "pixel " << p;
    ASSERT_EQ(skipping.opticalDepth[p], every.opticalDepth[p]) << "pixel " << p;
    ASSERT_EQ(skipping.transmittance[p], every.transmittance[p]) << "pixel " << p;
    ASSERT_EQ(skipping.tNear[p], every.tNear[p]) << "pixel " << p;
    ASSERT_EQ(skipping.tFar[p], every.tFar[p]) << "pixel " << p;
  }
  std::printf("%llu triangles, %llu skipped whole; terminated fragments %llu with the skip, %llu without\n",
              (unsigned long long)a.triangles, (unsigned long long)a.occludedTriangles,
              (unsigned long long)a.terminated, (unsigned long long)b.terminated);
  // Positive controls: the block turns opaque (measured: 1600 pixels end
  // under the cut, 1245 of 2860 triangles skipped, terminated fragments
  // 5059 against 17440), the skip took triangles away, and without it none
  // are skipped.
  int opaque = 0;
  for (float T : every.transmittance) opaque += T < cut ? 1 : 0;
  EXPECT_GT(opaque, 1000);
  EXPECT_GT(a.occludedTriangles, a.triangles / 4);
  EXPECT_EQ(b.occludedTriangles, 0u);
  EXPECT_LT(a.terminated, b.terminated);
}

// Hard cases the tests above skip. Rays exactly in a face's plane, along an
// edge, through a vertex, and axis-parallel: the crossing is finite and
// either misses or has tEnter <= tExit inside the tetrahedron's depth range,
// with attributes within the vertices' range. Measured: every such ray either
// misses or crosses a zero-length piece (grazing); none gives NaN.
TEST(Tetrahedra, GrazingAndAxisParallelRaysStayFinite) {
  Tetrahedron t;
  const vec3 p[4] = {vec3(0, 0, 0), vec3(1, 0, 0), vec3(0, 1, 0), vec3(0, 0, 1)};
  for (int k = 0; k < 4; ++k) t.v[k] = TetVertex{p[k], 0.25f * float(k), 1.0f + float(k)};
  std::vector<Ray> rays;
  for (const vec3 o : {vec3(-1, 0, 0), vec3(-1, 0.5f, 0), vec3(-1, 0.25f, 0.25f), vec3(-1, 0, 0.5f), vec3(-1, 1, 0)})
    rays.push_back(Ray{o, vec3(1, 0, 0)});  // along the faces z = 0 / y = 0, an edge, a vertex
  for (const vec3 o : {vec3(0.25f, -1, 0), vec3(0, -1, 0.25f), vec3(0.2f, 0.2f, -1), vec3(0, 0, -1)})
    rays.push_back(Ray{o, glm::normalize(o.y < 0 ? vec3(0, 1, 0) : vec3(0, 0, 1))});
  rays.push_back(Ray{vec3(-1, 1, 1), glm::normalize(vec3(1, -1, -1))});  // through the slanted face's centre... and a vertex
  rays.push_back(Ray{vec3(0.5f, 0.5f, -1), vec3(0, 0, 1)});             // grazes the slanted face's edge x + y = 1
  size_t crossed = 0;
  for (const Ray& r : rays) {
    TetCrossing c{};
    if (!crossTetrahedron(t, r, 0.0f, 100.0f, c)) continue;
    ++crossed;
    for (float v : {c.tEnter, c.tExit, c.sFront, c.sBack, c.kFront, c.kBack}) ASSERT_TRUE(std::isfinite(v));
    EXPECT_LE(c.tEnter, c.tExit);
    EXPECT_GE(c.sFront, -1e-5f);
    EXPECT_LE(c.sFront, 0.75f + 1e-5f);
    EXPECT_GE(c.kBack, 1.0f - 1e-5f);
    EXPECT_LE(c.kBack, 4.0f + 1e-5f);
  }
  std::printf("grazing and axis-parallel rays: %zu of %zu report a crossing\n", crossed, rays.size());
}

// Degenerate input to the projector: a flat tetrahedron (four coplanar
// vertices), one edge-on to the camera, a sliver of 1e-6 m, and one through
// the near plane. Nothing non-finite reaches the buffer, and zero-volume
// tetrahedra add no optical depth.
TEST(ProjectedTetrahedra, DegenerateAndSliverTetrahedraStayFinite) {
  const PreintegrationTable3D table = testTable(4.0);
  const CameraView view = testView(vec3(0.0f, 0.0f, 5.0f), vec3(0.0f), 48, 48, 40.0f);
  auto tet = [](vec3 a, vec3 b, vec3 c, vec3 d) {
    Tetrahedron t;
    const vec3 p[4] = {a, b, c, d};
    for (int k = 0; k < 4; ++k) t.v[k] = TetVertex{p[k], 0.5f, 1.0f};
    return t;
  };
  const std::vector<Tetrahedron> flat = {
      tet(vec3(-1, -1, 0), vec3(1, -1, 0), vec3(0, 1, 0), vec3(0, 0, 0)),             // coplanar
      tet(vec3(-1, 0, -1), vec3(1, 0, -1), vec3(0, 0, 1), vec3(0.2f, 0, 0.3f)),       // in a plane through the eye's axis
  };
  const std::vector<Tetrahedron> awkward = {
      tet(vec3(-1, -1, 0), vec3(1, -1, 0), vec3(0, 1, 0), vec3(0, 0, 1e-6f)),         // a sliver
      tet(vec3(-0.5f, -0.5f, 3), vec3(0.5f, -0.5f, 3), vec3(0, 0.5f, 3), vec3(0, 0, 6)),  // through the camera's plane
  };
  for (const auto* set : {&flat, &awkward}) {
    ProjectionBuffer buffer;
    projectTetrahedra(view, *set, table, nullptr, buffer);
    for (size_t p = 0; p < buffer.opticalDepth.size(); ++p) {
      ASSERT_TRUE(std::isfinite(buffer.opticalDepth[p])) << p;
      ASSERT_TRUE(std::isfinite(buffer.color[p].x) && std::isfinite(buffer.color[p].y) && std::isfinite(buffer.color[p].z)) << p;
      ASSERT_GE(buffer.opticalDepth[p], 0.0f);
      if (set == &flat) {
        ASSERT_EQ(buffer.opticalDepth[p], 0.0f) << "a zero-volume tetrahedron absorbed at pixel " << p;
      }
    }
  }
}

// The parallel build of a frame's tetrahedra (clouds' leaves, fog's prisms)
// is the serial loop: the same tetrahedra in the same order, forwards and
// reversed, on 1 and 4 threads, for counts around the run size; items that
// emit nothing are kept out. A run buffer left from a longer call is reused.
TEST(TetrahedraRuns, GatherIsTheSerialLoopOnAnyThreadCount) {
  // Item i emits i % 4 tetrahedra whose first vertex names (item, piece).
  auto emit = [](int i, std::vector<Tetrahedron>& out) {
    for (int piece = 0; piece < i % 4; ++piece) {
      Tetrahedron t;
      t.v[0].position = vec3(float(i), float(piece), 0.0f);
      out.push_back(t);
    }
  };
  const int grain = TetrahedraRuns::kGrain;
  TetrahedraRuns runs;
  for (int count : {5 * grain + 37, 0, 1, grain, grain + 1, 3 * grain}) {
    std::vector<Tetrahedron> serial;
    for (int i = 0; i < count; ++i) emit(i, serial);
    std::vector<Tetrahedron> backwards(serial.rbegin(), serial.rend());
    for (int threads : {1, 4}) {
      for (bool reversed : {false, true}) {
        std::vector<Tetrahedron> out(7);  // what was there is replaced
        ThreadArena(threads).execute([&] { runs.gather(count, reversed, out, emit); });
        const std::vector<Tetrahedron>& want = reversed ? backwards : serial;
        ASSERT_EQ(out.size(), want.size()) << count << " items, " << threads << " threads";
        for (size_t k = 0; k < want.size(); ++k)
          ASSERT_EQ(out[k].v[0].position, want[k].v[0].position) << count << " items, tetrahedron " << k;
      }
    }
  }
  // The first count used 6 runs: the work was split.
  EXPECT_EQ(runs.runs.size(), 6u);
}

}  // namespace
}  // namespace nimbus
