// The terrain C-LOD (terrain_lod.h): watertight meshes, propagation,
// monotonicity, the screen-space error bound, geomorphing; the fog prisms'
// conforming split; tile reuse.
#include <gtest/gtest.h>

#include <functional>
#include <map>
#include <random>
#include <set>
#include <unordered_set>

#include "nimbus/content/terrain_sources.h"
#include "nimbus/terrain/fog_medium.h"
#include "nimbus/terrain/lod_error.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/terrain/terrain_lod.h"
#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/view.h"

namespace nimbus {
namespace {

std::shared_ptr<HeightField> rough(int size = 129, float spacing = 20.0f) {
  ProceduralTerrainParams p;
  p.size = size;
  p.spacing = spacing;
  p.height = 600.0f;
  p.seed = 3;
  return *makeProceduralTerrain(p);
}

std::shared_ptr<HeightField> flat(int size = 129, float spacing = 20.0f) {
  return std::make_shared<HeightField>(size, spacing, std::vector<float>(size_t(size) * size_t(size), 50.0f));
}

struct Tri {
  uint32_t s[3];
};

std::vector<Tri> triangles(const TerrainMesh& m) {
  std::vector<Tri> out;
  for (const TerrainTile& t : m.tiles)
    for (size_t k = 0; k < t.indices.size(); k += 3)
      out.push_back(Tri{{t.samples[t.indices[k]], t.samples[t.indices[k + 1]], t.samples[t.indices[k + 2]]}});
  return out;
}

vec3 randomEye(std::mt19937& rng, const HeightField& f) {
  std::uniform_real_distribution<float> u(-0.2f, 1.2f), h(0.0f, 1.0f);
  return vec3(u(rng) * f.extent().x, f.maxHeight() * (0.2f + 2.0f * h(rng) * h(rng)), u(rng) * f.extent().x);
}

TerrainLodParams params(float c, float C = 4.0f, bool morph = true) {
  TerrainLodParams p;
  p.accuracy = c;
  p.minimumAccuracy = C;
  p.morphing = morph;
  p.frustumCulling = false;
  return p;
}

// Every interior edge in exactly two triangles, boundary edges in one, and
// no vertex of the mesh strictly inside any edge (no T-junctions).
void expectWatertight(const TerrainMesh& mesh, int n) {
  const std::vector<Tri> tris = triangles(mesh);
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  std::unordered_set<uint32_t> used;
  for (const Tri& t : tris)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = t.s[k], b = t.s[(k + 1) % 3];
      edges[{std::min(a, b), std::max(a, b)}]++;
      used.insert(a);
    }
  auto onBoundary = [&](uint32_t a, uint32_t b) {
    const int ai = int(a % n), aj = int(a / n), bi = int(b % n), bj = int(b / n);
    return (ai == bi && (ai == 0 || ai == n - 1)) || (aj == bj && (aj == 0 || aj == n - 1));
  };
  for (const auto& [e, count] : edges) {
    const int expected = onBoundary(e.first, e.second) ? 1 : 2;
    ASSERT_EQ(count, expected) << "edge " << e.first << "-" << e.second;
    const int ai = int(e.first % n), aj = int(e.first / n), bi = int(e.second % n), bj = int(e.second / n);
    const int steps = std::max(std::abs(bi - ai), std::abs(bj - aj));
    const int si = (bi - ai) / steps, sj = (bj - aj) / steps;
    for (int k = 1; k < steps; ++k)
      ASSERT_FALSE(used.count(uint32_t(aj + k * sj) * uint32_t(n) + uint32_t(ai + k * si)))
          << "T-junction on edge " << e.first << "-" << e.second;
  }
  // Shared vertices have one position, whichever tile they are in.
  std::map<uint32_t, vec3> where;
  for (const TerrainTile& t : mesh.tiles)
    for (size_t v = 0; v < t.samples.size(); ++v) {
      const vec3 p = t.positions[v] + t.origin;
      auto [it, fresh] = where.emplace(t.samples[v], p);
      if (!fresh) {
        ASSERT_EQ(it->second, p);
      }
    }
}

TEST(TerrainLod, WatertightForRandomCameras) {
  auto f = rough();
  TerrainLod lod(f, nullptr, 4.0f);
  std::mt19937 rng(1);
  TerrainMesh mesh;
  for (int k = 0; k < 60; ++k) {
    const vec3 eye = randomEye(rng, *f);
    lod.update(eye, params(k % 3 == 0 ? 5.0f : 60.0f));
    lod.mesh(eye, 8, false, mesh);
    ASSERT_NO_FATAL_FAILURE(expectWatertight(mesh, f->size())) << "eye " << k;
  }
}

// A field with a spacing per axis (a resampled non-square raster, or an
// SRTM tile): the mesh stays watertight and every vertex sits at its
// sample's (i * spacing.x, j * spacing.z).
TEST(TerrainLod, AnisotropicSpacingPlacesSamplesPerAxis) {
  auto square = rough();
  auto f = std::make_shared<HeightField>(square->size(), vec2(20.0f, 8.0f), square->heights());
  const int n = f->size();
  TerrainLod lod(f, nullptr, 4.0f);
  std::mt19937 rng(5);
  TerrainMesh mesh;
  size_t vertices = 0;
  for (int k = 0; k < 20; ++k) {
    vec3 eye = randomEye(rng, *f);
    eye.z *= f->extent().y / f->extent().x;
    lod.update(eye, params(k % 2 == 0 ? 5.0f : 60.0f));
    lod.mesh(eye, 8, false, mesh);
    ASSERT_NO_FATAL_FAILURE(expectWatertight(mesh, n)) << "eye " << k;
    for (const TerrainTile& t : mesh.tiles)
      for (size_t v = 0; v < t.samples.size(); ++v, ++vertices) {
        const int i = int(t.samples[v] % uint32_t(n)), j = int(t.samples[v] / uint32_t(n));
        const vec3 p = t.positions[v] + t.origin;
        ASSERT_NEAR(p.x, float(i) * 20.0f, 1e-3f);
        ASSERT_NEAR(p.z, float(j) * 8.0f, 1e-3f);
      }
  }
  EXPECT_GT(vertices, 1000u);
}

TEST(TerrainLod, RefinedNodesHaveRefinedParentsAndNeighbours) {
  auto f = rough();
  const int n = f->size();
  TerrainLod lod(f, nullptr, 4.0f);
  std::mt19937 rng(2);
  size_t checked = 0;
  for (int k = 0; k < 2000; ++k) {
    const vec3 eye = randomEye(rng, *f);
    lod.update(eye, params(std::uniform_real_distribution<float>(1.0f, 200.0f)(rng),
                           std::uniform_real_distribution<float>(2.0f, 12.0f)(rng)));
    for (int h = 1; h < lod.rootHalf(); h *= 2)
      for (int cj = h; cj < n; cj += 2 * h)
        for (int ci = h; ci < n; ci += 2 * h) {
          if (!lod.refined(ci, cj) || h == 1) continue;  // h = 1 nodes have no children
          // The parent, and the parent-sized neighbours across this node's outer edges.
          const int H = 2 * h;
          const int pi = (ci / (2 * H)) * 2 * H + H, pj = (cj / (2 * H)) * 2 * H + H;
          ASSERT_TRUE(lod.refined(pi, pj));
          const int ni = ci < pi ? pi - 2 * H : pi + 2 * H, nj = cj < pj ? pj - 2 * H : pj + 2 * H;
          if (ni >= 0 && ni < n) {
            ASSERT_TRUE(lod.refined(ni, pj)) << "neighbour in x of " << ci << "," << cj << " h " << h;
          }
          if (nj >= 0 && nj < n) {
            ASSERT_TRUE(lod.refined(pi, nj)) << "neighbour in z of " << ci << "," << cj << " h " << h;
          }
          ++checked;
        }
  }
  EXPECT_GT(checked, 10000u);
}

TEST(TerrainLod, MonotoneInAccuracyFullGridAndFlatStaysCoarse) {
  auto f = rough();
  TerrainLod lod(f, nullptr, 4.0f);
  const vec3 eye(0.3f * f->extent().x, 900.0f, 0.4f * f->extent().x);
  TerrainMesh mesh;
  size_t previous = 0;
  for (float c : {0.0f, 1.0f, 3.0f, 10.0f, 30.0f, 100.0f, 1000.0f}) {
    lod.update(eye, params(c));
    lod.mesh(eye, 8, false, mesh);
    EXPECT_GE(mesh.triangles(), previous) << "c " << c;
    previous = mesh.triangles();
  }
  previous = 0;
  for (float C : {2.0f, 3.0f, 5.0f, 8.0f, 16.0f}) {
    lod.update(eye, params(20.0f, C));
    lod.mesh(eye, 8, false, mesh);
    EXPECT_GE(mesh.triangles(), previous) << "C " << C;
    previous = mesh.triangles();
  }
  const size_t full = size_t(2) * size_t(f->size() - 1) * size_t(f->size() - 1);
  lod.update(eye, params(1e9f, 16.0f));
  lod.mesh(eye, 8, false, mesh);
  EXPECT_EQ(mesh.triangles(), full);

  // A flat terrain: no roughness, so c has no effect and only C refines near the eye.
  TerrainLod flatLod(flat(), nullptr, 4.0f);
  size_t counts[2];
  for (int k = 0; k < 2; ++k) {
    flatLod.update(eye, params(k == 0 ? 1.0f : 1e6f));
    flatLod.mesh(eye, 8, false, mesh);
    counts[k] = mesh.triangles();
  }
  EXPECT_EQ(counts[0], counts[1]);
  EXPECT_LT(counts[0], full / 20);
  EXPECT_EQ(flatLod.localError(64, 64), 0.0f);
}

// The largest change of the surface at any sample between consecutive
// frames of a straight flight with the given step.
float largestJump(const std::shared_ptr<HeightField>& f, float step, bool morphing, int frames) {
  TerrainLod lod(f, nullptr, 4.0f);
  TerrainMesh mesh;
  std::vector<float> previous;
  float worst = 0.0f;
  const vec3 start(0.1f * f->extent().x, 500.0f, 0.5f * f->extent().x), dir(1.0f, 0.0f, 0.0f);
  for (int k = 0; k < frames; ++k) {
    const vec3 eye = start + float(k) * step * dir;
    lod.update(eye, params(30.0f, 4.0f, morphing));
    lod.mesh(eye, 8, false, mesh);
    std::vector<float> h;
    meshHeightsAtSamples(mesh, *f, h);
    if (!previous.empty())
      for (size_t i = 0; i < h.size(); ++i) worst = std::max(worst, std::abs(h[i] - previous[i]));
    previous = std::move(h);
  }
  return worst;
}

TEST(TerrainLod, GeomorphingJumpsShrinkWithTheStep) {
  auto f = rough();
  const float distance = 800.0f;
  const float coarse = largestJump(f, 16.0f, true, int(distance / 16.0f));
  const float medium = largestJump(f, 8.0f, true, int(distance / 8.0f));
  const float fine = largestJump(f, 4.0f, true, int(distance / 4.0f));
  const float noMorph = largestJump(f, 4.0f, false, int(distance / 4.0f));
  RecordProperty("jump_16m", std::to_string(coarse));
  RecordProperty("jump_8m", std::to_string(medium));
  RecordProperty("jump_4m", std::to_string(fine));
  RecordProperty("jump_4m_without_morphing", std::to_string(noMorph));
  EXPECT_LT(medium, coarse);
  EXPECT_LT(fine, medium);
  EXPECT_LT(fine, 0.7f * coarse);
  EXPECT_GT(noMorph, 3.0f * fine) << "without geomorphing refinement pops";
}

// The knob's promise (terrain.h): an unrefined node's vertical error seen
// from the camera subtends at most pixelError pixels at the image centre;
// off axis a vertical segment projects up to 1 / cos^2 of the angle longer.
TEST(TerrainLod, ScreenSpaceErrorStaysUnderThePixelBudget) {
  auto f = rough(257, 10.0f);
  const int n = f->size();
  TerrainLod lod(f, nullptr, 8.0f);
  CameraView cam;
  cam.width = 640;
  cam.height = 360;
  cam.verticalFovRadians = glm::radians(50.0f);
  const float tanY = std::tan(0.5f * cam.verticalFovRadians), tanX = tanY * cam.aspect();
  const float offAxis = 1.0f + tanX * tanX + tanY * tanY;  // 1 / cos^2 at the image corner
  std::mt19937 rng(9);
  TerrainMesh mesh;
  for (float tau : {0.5f, 1.0f, 2.0f, 4.0f}) {
    float worst = 0.0f;
    for (int k = 0; k < 12; ++k) {
      const vec3 eye = randomEye(rng, *f);
      const vec3 target(std::uniform_real_distribution<float>(0.2f, 0.8f)(rng) * f->extent().x, 0.0f,
                        std::uniform_real_distribution<float>(0.2f, 0.8f)(rng) * f->extent().x);
      cam.position = eye;
      cam.rotation = lookAtRotation(eye, target);
      TerrainLodParams p = params(pixelAccuracy(tau, 8.0f, cam.height, cam.verticalFovRadians), 8.0f);
      lod.update(eye, p);
      lod.mesh(eye, 8, false, mesh);
      std::vector<float> approx;
      meshHeightsAtSamples(mesh, *f, approx);
      const vec3 fwd = cam.forward(), right = cam.right(), up = cam.up();
      const float focal = 0.5f * float(cam.height) / tanY;
      auto project = [&](const vec3& q) {
        const vec3 d = q - eye;
        const float z = glm::dot(d, fwd);
        return vec2(focal * glm::dot(d, right) / z, focal * glm::dot(d, up) / z);
      };
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          const vec3 truth(float(i) * f->spacing().x, f->at(i, j), float(j) * f->spacing().x);
          const float z = glm::dot(truth - eye, fwd);
          if (z < 1.0f) continue;
          const vec2 a = project(truth);
          if (std::abs(a.x) > 0.5f * float(cam.width) || std::abs(a.y) > 0.5f * float(cam.height)) continue;
          const vec2 b = project(vec3(truth.x, approx[size_t(j) * n + i], truth.z));
          worst = std::max(worst, glm::length(a - b));
        }
    }
    RecordProperty("max_px_error_tau_" + std::to_string(int(tau * 10)), std::to_string(worst));
    EXPECT_LE(worst, tau * offAxis) << "pixel budget " << tau;
    EXPECT_GT(worst, 0.02f * tau) << "the test measures something";
  }
}

// The same promise at full size, on issue 17's setting (the procedural
// 2049^2 field, 10 m, 1400 m, seed 7; cameras 300-2000 m above the ground,
// 10-25 degrees down, 1280x720, 50 degrees; frustum culling as in a frame;
// the Terrain defaults): the error of every sample in view against the
// mesh, pooled over 8 cameras. The documented bound is tau / cos^2 at the
// image corners (1.9 tau); measured: max 1.46 / 1.51 / 1.50 tau and p99
// 0.86 / 0.81 / 0.76 tau for tau = 1 / 2 / 4 (6.9 M samples in view),
// asserted with 6-8 % of margin. And at that size the mesh stays
// watertight (no culling).
TEST(TerrainLod, ScreenSpaceErrorStaysUnderThePixelBudgetAt2049) {
  ProceduralTerrainParams fp;  // the defaults are issue 17's setting
  ASSERT_EQ(fp.size, 2049);
  const std::shared_ptr<const HeightField> f = *makeProceduralTerrain(fp);
  const Terrain defaults;
  TerrainLod lod(f, nullptr, defaults.lod.minimumAccuracy);
  const std::vector<CameraView> cameras = terrainEfficiencyCameras(*f, 8);
  const CameraView& c0 = cameras.front();
  const float tanY = std::tan(0.5f * c0.verticalFovRadians), tanX = tanY * c0.aspect();
  const float offAxis = 1.0f + tanX * tanX + tanY * tanY;
  TerrainMesh mesh;
  std::vector<float> approx;
  const struct {
    float tau, maxPerTau, p99PerTau;
  } limits[] = {{1.0f, 1.57f, 0.92f}, {2.0f, 1.61f, 0.87f}, {4.0f, 1.6f, 0.82f}};
  for (const auto& limit : limits) {
    ScreenErrorHistogram hist;
    for (const CameraView& cam : cameras) {
      TerrainLodParams p = defaults.lod;
      p.accuracy = pixelAccuracy(limit.tau, p.minimumAccuracy, cam.height, cam.verticalFovRadians);
      TerrainCulling culling;
      culling.planes = terrainFrustumPlanes(cam, vec3(0.0f));
      lod.update(cam.position, p, &culling);
      lod.mesh(cam.position, defaults.tileSize / 2, false, mesh);
      meshHeightsAtSamples(mesh, *f, approx);
      addScreenErrors(cam, *f, approx, hist);
    }
    const float p99 = hist.quantile(0.99);
    std::printf("tau %.0f: %llu samples in view, p99 %.3f px, max %.3f px\n", limit.tau,
                (unsigned long long)hist.count, p99, hist.largest);
    RecordProperty("p99_px_tau_" + std::to_string(int(limit.tau)), std::to_string(p99));
    RecordProperty("max_px_tau_" + std::to_string(int(limit.tau)), std::to_string(hist.largest));
    EXPECT_GT(hist.count, 8u * 500000u) << "the cameras see the terrain";
    EXPECT_LE(hist.largest, limit.tau * offAxis) << "the documented bound, tau " << limit.tau;
    EXPECT_LE(hist.largest, limit.maxPerTau * limit.tau) << "the measured worst case, tau " << limit.tau;
    EXPECT_LE(p99, limit.p99PerTau * limit.tau) << "tau " << limit.tau;
    EXPECT_GT(p99, 0.5f * limit.tau) << "the mesh spends the budget (not refined far past it)";
  }
  // The refinement asks a node's box only of the planes its parent's box
  // straddles: the same decisions as asking every plane of every node
  // (boxOutside), and most nodes need no plane test at all.
  for (const CameraView& cam : cameras) {
    TerrainLodParams p = defaults.lod;
    p.accuracy = pixelAccuracy(2.0f, p.minimumAccuracy, cam.height, cam.verticalFovRadians);
    TerrainCulling culling;
    culling.planes = terrainFrustumPlanes(cam, vec3(0.0f));
    culling.towardsSun = glm::normalize(vec3(0.4f, 0.5f, -0.3f));
    lod.update(cam.position, p, &culling);
    const uint64_t tests = lod.planeTests();
    size_t visited = 0;
    std::function<void(int, int, int)> check = [&](int ci, int cj, int h) {
      ++visited;
      const bool outside = lod.boxOutside(ci, cj, h, culling);
      ASSERT_EQ(lod.culled(ci, cj), outside) << "node " << ci << " " << cj << " " << h;
      if (outside) return;
      const bool refine = lod.criterion(cam.position, ci, cj, h, p) < 1.0f;
      ASSERT_EQ(lod.refined(ci, cj), refine) << "node " << ci << " " << cj << " " << h;
      if (!refine || h < 2) return;
      const int q = h / 2;
      for (int dj : {-q, q})
        for (int di : {-q, q}) check(ci + di, cj + dj, q);
    };
    const int r = lod.rootHalf();
    check(r, r, r);
    // Measured: 0.23-0.64 plane tests a node (of 5 planes).
    std::printf("%zu nodes visited, %llu plane tests (%.2f a node)\n", visited, (unsigned long long)tests,
                double(tests) / double(visited));
    EXPECT_LT(double(tests), 0.3 * double(visited * culling.planes.size()));
    EXPECT_GT(tests, 0u);
  }
  for (int k : {0, 7}) {  // the lowest and the highest camera
    TerrainLodParams p = defaults.lod;
    p.accuracy = pixelAccuracy(2.0f, p.minimumAccuracy, cameras[size_t(k)].height, cameras[size_t(k)].verticalFovRadians);
    p.frustumCulling = false;
    lod.update(cameras[size_t(k)].position, p);
    lod.mesh(cameras[size_t(k)].position, defaults.tileSize / 2, false, mesh);
    ASSERT_NO_FATAL_FAILURE(expectWatertight(mesh, f->size())) << "camera " << k;
  }
}

TEST(TerrainLod, FogDrivesRefinementAndPrismsConform) {
  auto f = rough();
  auto fog = fogFillingValleys(*f, 150.0f);
  TerrainLod withFog(f, fog, 4.0f), without(f, nullptr, 4.0f);
  const vec3 eye(0.5f * f->extent().x, 700.0f, 0.5f * f->extent().x);
  TerrainMesh a, b;
  withFog.update(eye, params(20.0f));
  withFog.mesh(eye, 8, true, a);
  without.update(eye, params(20.0f));
  without.mesh(eye, 8, false, b);
  EXPECT_GT(a.triangles(), b.triangles()) << "the fog map's deviations refine too";
  ASSERT_FALSE(a.fogPrisms.empty());
  for (const FogPrism& p : a.fogPrisms)
    EXPECT_TRUE(p.thickness[0] > 0.0f || p.thickness[1] > 0.0f || p.thickness[2] > 0.0f) << "zero-height prism kept";

  // Conforming: every tetrahedron face is shared by two tetrahedra unless it
  // is on the ground, on the fog top, degenerate, or on the terrain's border.
  std::vector<Tetrahedron> tets;
  for (const FogPrism& p : a.fogPrisms) fogPrismTetrahedra(p, vec3(0.0f), 0.0f, eye, tets);
  auto key = [](const vec3& p) { return std::tuple<float, float, float>(p.x, p.y, p.z); };
  std::map<std::vector<std::tuple<float, float, float>>, int> faces;
  for (const Tetrahedron& t : tets)
    for (int skip = 0; skip < 4; ++skip) {
      std::vector<std::tuple<float, float, float>> face;
      for (int v = 0; v < 4; ++v)
        if (v != skip) face.push_back(key(t.v[v].position));
      std::sort(face.begin(), face.end());
      faces[face]++;
    }
  const float e = f->extent().x;
  int open = 0;
  for (const auto& [face, count] : faces) {
    ASSERT_LE(count, 2);
    if (count == 2) continue;
    const vec3 p0(std::get<0>(face[0]), std::get<1>(face[0]), std::get<2>(face[0]));
    const vec3 p1(std::get<0>(face[1]), std::get<1>(face[1]), std::get<2>(face[1]));
    const vec3 p2(std::get<0>(face[2]), std::get<1>(face[2]), std::get<2>(face[2]));
    const vec3 nrm = glm::cross(p1 - p0, p2 - p0);
    if (glm::length(nrm) < 1e-3f) continue;                       // degenerate
    if (std::abs(nrm.y) > 1e-6f * glm::length(nrm)) continue;     // ground or top (not vertical)
    const bool border = (p0.x == p1.x && p1.x == p2.x && (p0.x == 0.0f || p0.x == e)) ||
                        (p0.z == p1.z && p1.z == p2.z && (p0.z == 0.0f || p0.z == e));
    if (border) continue;
    // A vertical face next to a dropped prism would have zero thickness there.
    ++open;
  }
  EXPECT_EQ(open, 0) << "vertical faces not shared by two tetrahedra";
}

// The tiles' subtrees are meshed in parallel and concatenated: the fog's
// prisms (their visibility order) and the triangles must be those of one
// tile, which is meshed in one piece, whatever the tile size.
TEST(TerrainLod, ParallelTilesGiveTheOneTileMeshAndPrismOrder) {
  auto f = rough();
  auto fog = fogFillingValleys(*f, 150.0f);
  TerrainLod lod(f, fog, 4.0f);
  for (const vec3& eye : {vec3(0.5f * f->extent().x, 700.0f, 0.5f * f->extent().x), vec3(-300.0f, 400.0f, 900.0f)}) {
    lod.update(eye, params(20.0f));
    TerrainMesh whole, tiled;
    lod.mesh(eye, lod.rootHalf(), true, whole);
    lod.mesh(eye, 4, true, tiled);
    ASSERT_EQ(whole.tiles.size(), 1u);
    EXPECT_GT(tiled.tiles.size(), 8u) << "the positive control: many tiles, meshed apart";
    ASSERT_EQ(whole.fogPrisms.size(), tiled.fogPrisms.size());
    ASSERT_FALSE(whole.fogPrisms.empty());
    for (size_t i = 0; i < whole.fogPrisms.size(); ++i)
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(whole.fogPrisms[i].sample[k], tiled.fogPrisms[i].sample[k]) << "prism " << i;
        ASSERT_EQ(whole.fogPrisms[i].bottom[k], tiled.fogPrisms[i].bottom[k]) << "prism " << i;
        ASSERT_EQ(whole.fogPrisms[i].thickness[k], tiled.fogPrisms[i].thickness[k]) << "prism " << i;
      }
    // The same triangles, tile by tile in order, as sample indices.
    std::vector<uint32_t> a, b;
    for (const TerrainTile& t : whole.tiles)
      for (uint32_t v : t.indices) a.push_back(t.samples[v]);
    for (const TerrainTile& t : tiled.tiles)
      for (uint32_t v : t.indices) b.push_back(t.samples[v]);
    EXPECT_EQ(a, b);
  }
}

TEST(TerrainLod, ZeroThicknessFogMakesNoPrisms) {
  auto f = rough();
  TerrainLod lod(f, fogFillingValleys(*f, -10.0f), 4.0f);
  const vec3 eye(0.5f * f->extent().x, 700.0f, 0.5f * f->extent().x);
  TerrainMesh m;
  lod.update(eye, params(20.0f));
  lod.mesh(eye, 8, true, m);
  EXPECT_GT(m.triangles(), 0u);
  EXPECT_TRUE(m.fogPrisms.empty());
}

TEST(TerrainLod, PropagationFactorAndPixelAccuracy) {
  EXPECT_LE(TerrainLod::propagationFactor(2.0f), 1.0f);
  EXPECT_NEAR(TerrainLod::propagationFactor(1e6f), 0.5f, 1e-5f);
  // c = focal / (tau (C - sqrt(2)/2)).
  const float focal = 180.0f / std::tan(0.5f * glm::radians(60.0f));
  EXPECT_NEAR(pixelAccuracy(2.0f, 8.0f, 360, glm::radians(60.0f)), focal / (2.0f * (8.0f - 0.70710678f)), 1e-3f);
}

TEST(TerrainLod, FrustumCullingDropsNodesBehindTheCamera) {
  auto f = rough();
  TerrainLod lod(f, nullptr, 4.0f);
  const vec3 eye(0.5f * f->extent().x, 700.0f, 0.5f * f->extent().x);
  TerrainMesh all, culled;
  lod.update(eye, params(30.0f));
  lod.mesh(eye, 8, false, all);
  TerrainCulling c;
  c.planes.push_back(vec4(1.0f, 0.0f, 0.0f, eye.x));  // keep x >= eye.x
  c.towardsSun = vec3(0.0f, -1.0f, 0.0f);             // no sun: no shadow sweep
  TerrainLodParams p = params(30.0f);
  p.frustumCulling = true;
  lod.update(eye, p, &c);
  lod.mesh(eye, 8, false, culled);
  EXPECT_LT(culled.triangles(), all.triangles() * 3 / 4);
  for (const TerrainTile& t : culled.tiles)
    for (const vec3& v : t.positions) EXPECT_GE(v.x + t.origin.x, eye.x - 2.0f * f->extent().x / 16.0f);
  // With the sun low in -x, nodes behind the plane that shadow the kept half stay.
  c.towardsSun = glm::normalize(vec3(-1.0f, 0.3f, 0.0f));
  lod.update(eye, p, &c);
  TerrainMesh swept;
  lod.mesh(eye, 8, false, swept);
  EXPECT_GT(swept.triangles(), culled.triangles());
}

}  // namespace
}  // namespace nimbus
