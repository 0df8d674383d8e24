// The cloud C-LOD octree (paper 004, Secs. 2-3): errors, their propagation
// through quantisation, the refinement criterion, the conforming mesh at
// level differences of 1 to 3, volumetric morphing without popping, and the
// two lighting models.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

#include "nimbus/clouds/cloud.h"
#include "nimbus/clouds/cloud_lod.h"
#include "nimbus/media/tetrahedra.h"

namespace nimbus {
namespace {

using FieldFn = std::function<float(const vec3&)>;

std::shared_ptr<CloudField> makeField(glm::ivec3 dims, const FieldFn& density, const FieldFn& light) {
  auto f = CloudField::create(dims, 1.0f, "test field");
  EXPECT_TRUE(f.ok());
  std::shared_ptr<CloudField> field = *f;
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x) {
        const vec3 p{float(x), float(y), float(z)};
        field->density()[field->index(x, y, z)] = density(p);
        field->light()[field->index(x, y, z)] = light(p);
      }
  field->updateRanges();
  return field;
}

// Deterministic value noise: smooth enough to have structure at every level,
// rough enough that no node is exactly linear.
float hashNoise(const vec3& p, uint32_t seed) {
  uint32_t h = uint32_t(int(p.x)) * 73856093u ^ uint32_t(int(p.y)) * 19349663u ^ uint32_t(int(p.z)) * 83492791u ^ seed;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return float(h & 0xffffu) / 65535.0f;
}
float noiseField(const vec3& p) {
  return 0.5f + 0.3f * std::sin(0.31f * p.x + 0.17f * p.y) * std::cos(0.23f * p.z) + 0.2f * hashNoise(p, 7);
}
float noiseLight(const vec3& p) { return 0.4f + 0.3f * std::cos(0.2f * p.x - 0.4f * p.z) + 0.1f * hashNoise(p, 3); }

// A field with strong local structure in one corner and flat elsewhere, so
// that refinement leaves neighbours of very different levels.
float cornerBlob(const vec3& p) {
  const float r = glm::length(p - vec3(3.0f, 4.0f, 5.0f));
  return 0.05f + std::exp(-r * r / 6.0f) * (1.0f + 0.3f * std::sin(2.1f * p.x + 1.3f * p.y));
}

TEST(CloudField, LatticeMustBeAPowerOfTwoForest) {
  auto paper = CloudField::create({513, 65, 513}, 20.0f);
  ASSERT_TRUE(paper.ok());
  EXPECT_EQ((*paper)->rootLevel(), 6);
  EXPECT_EQ((*paper)->roots(), glm::ivec3(8, 1, 8));
  EXPECT_FALSE(CloudField::create({64, 64, 64}, 1.0f).ok());  // 63 cells: odd
  EXPECT_FALSE(CloudField::create({2, 9, 9}, 1.0f).ok());
  EXPECT_FALSE(CloudField::create({9, 9, 9}, 0.0f).ok());
}

TEST(CloudLod, ErrorIsZeroForLinearFields) {
  auto field = makeField({33, 17, 33}, [](const vec3& p) { return 0.2f + 0.01f * p.x - 0.02f * p.y + 0.015f * p.z; },
                         [](const vec3& p) { return 0.5f - 0.005f * p.x + 0.01f * p.z; });
  CloudLod lod(field);
  for (int l = 1; l <= lod.levels(); ++l) {
    const glm::ivec3 n = lod.nodeCount(l);
    for (int z = 0; z < n.z; ++z)
      for (int y = 0; y < n.y; ++y)
        for (int x = 0; x < n.x; ++x) EXPECT_LT(lod.localError(l, {x, y, z}), 2e-6f) << "level " << l;
  }
}

TEST(CloudLod, ErrorIsPositiveWhereTheCoarseTetrahedraMissTheData) {
  auto field = makeField({17, 17, 17}, noiseField, noiseLight);
  CloudLod lod(field);
  for (int l = 1; l <= lod.levels(); ++l) {
    const glm::ivec3 n = lod.nodeCount(l);
    for (int z = 0; z < n.z; ++z)
      for (int y = 0; y < n.y; ++y)
        for (int x = 0; x < n.x; ++x) EXPECT_GT(lod.error(l, {x, y, z}), 0.0f);
  }
}

// Eqs. 2-5 after 16-bit quantisation: wherever a child would be refined its
// parent is too, for eyes inside, near and far from the lattice.
TEST(CloudLod, PropagatedErrorRefinesEveryParentOfARefinedChild) {
  auto field = makeField({33, 17, 17}, noiseField, noiseLight);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-40.0f, 70.0f);
  std::uniform_real_distribution<float> logc(-1.0f, 4.0f), bigC(1.0f, 6.0f);
  size_t checked = 0;
  for (int i = 0; i < 3000; ++i) {
    CloudLodParams params;
    params.accuracy = std::pow(10.0f, logc(rng));
    params.minimumAccuracy = bigC(rng);
    CloudLod lod(field, params.minimumAccuracy);
    const vec3 eye(u(rng), u(rng) * 0.5f, u(rng) * 0.5f);
    for (int l = 2; l <= lod.levels(); ++l) {
      const glm::ivec3 n = lod.nodeCount(l);
      for (int z = 0; z < n.z; ++z)
        for (int y = 0; y < n.y; ++y)
          for (int x = 0; x < n.x; ++x) {
            const glm::ivec3 parent(x, y, z);
            const float ep = lod.refinementValue(l, parent, eye, params);
            for (int c = 0; c < 8; ++c) {
              const glm::ivec3 child = parent * 2 + glm::ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
              if (lod.refinementValue(l - 1, child, eye, params) > 1.0f) {
                ++checked;
                ASSERT_GT(ep, 1.0f) << "level " << l << " eye " << eye.x << "," << eye.y << "," << eye.z;
              }
            }
          }
    }
    if (i == 0) {
      EXPECT_NEAR(lod.kMax(), params.minimumAccuracy / (2.0f * params.minimumAccuracy - 0.5f * std::sqrt(3.0f)), 1e-6f);
    }
  }
  EXPECT_GT(checked, 10000u);
}

std::vector<uint8_t> refinedSet(const CloudLod& lod) {
  std::vector<uint8_t> out;
  for (int l = 1; l <= lod.levels(); ++l) {
    const glm::ivec3 n = lod.nodeCount(l);
    for (int z = 0; z < n.z; ++z)
      for (int y = 0; y < n.y; ++y)
        for (int x = 0; x < n.x; ++x) out.push_back(lod.refined(l, {x, y, z}));
  }
  return out;
}

TEST(CloudLod, RefinementIsMonotoneInBothAccuracies) {
  auto field = makeField({33, 17, 33}, noiseField, noiseLight);
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(-20.0f, 50.0f);
  for (int i = 0; i < 50; ++i) {
    const vec3 eye(u(rng), u(rng) * 0.5f, u(rng));
    auto refinedWith = [&](float c, float C) {
      CloudLod lod(field, C);
      lod.update(eye, CloudLodParams{c, C, true});
      return refinedSet(lod);
    };
    std::vector<uint8_t> previous;
    for (float c : {0.5f, 2.0f, 8.0f, 30.0f, 100.0f, 1000.0f}) {
      const std::vector<uint8_t> now = refinedWith(c, 2.0f);
      for (size_t k = 0; k < previous.size(); ++k) ASSERT_LE(previous[k], now[k]) << "c = " << c;
      previous = now;
    }
    previous.clear();
    for (float C : {1.0f, 1.5f, 2.0f, 3.0f, 5.0f}) {
      const std::vector<uint8_t> now = refinedWith(20.0f, C);
      for (size_t k = 0; k < previous.size(); ++k) ASSERT_LE(previous[k], now[k]) << "C = " << C;
      previous = now;
    }
  }
}

TEST(CloudLod, LargeAccuracyGivesTheFullOctree) {
  auto field = makeField({33, 17, 33}, noiseField, noiseLight);
  CloudLod lod(field);
  lod.update(vec3(-500.0f, 300.0f, 900.0f), CloudLodParams{1e9f, 2.0f, true});
  const CloudMesh mesh = lod.mesh(vec3(-500.0f, 300.0f, 900.0f), {}, -INFINITY);
  EXPECT_EQ(mesh.leaves.size(), size_t(32 * 16 * 32));
  for (const CloudLeaf& leaf : mesh.leaves) EXPECT_EQ(leaf.level, 0);
  EXPECT_EQ(mesh.tetrahedra(), size_t(5 * 32 * 16 * 32));
}

// The mesh leaf holding an index-space point, by descending the mesh's nodes.
const CloudLeaf* leafAt(const CloudMesh& mesh, const vec3& p) {
  for (int32_t r : mesh.roots) {
    int32_t i = r;
    const CloudMesh::Node* node = &mesh.nodes[size_t(i)];
    const float size = float(1 << node->level);
    if (glm::any(glm::lessThan(p, vec3(node->min))) || glm::any(glm::greaterThanEqual(p, vec3(node->min) + size))) continue;
    while (node->leaf < 0) {
      const float half = float(1 << (node->level - 1));
      const glm::ivec3 c = glm::ivec3(glm::greaterThanEqual(p, vec3(node->min) + half));
      i = node->child[c.x + 2 * c.y + 4 * c.z];
      if (i < 0) return nullptr;
      node = &mesh.nodes[size_t(i)];
    }
    return &mesh.leaves[size_t(node->leaf)];
  }
  return nullptr;
}

float leafValue(const CloudLeaf& leaf, const vec3& p) {
  const vec3 u = (p - vec3(leaf.min)) / float(1 << leaf.level);
  return cube::evaluate(leaf.f, leaf.parity, glm::clamp(u, vec3(0.0f), vec3(1.0f)));
}

// T-vertex substitution (Sec. 2.3) makes the field C0 across every leaf
// face, whatever the level difference between the two sides.
TEST(CloudLod, NoCracksAcrossLeafFacesAtLevelDifferencesOneToThree) {
  auto field = makeField({33, 33, 33}, cornerBlob, [](const vec3& p) { return 0.3f + 0.02f * p.y; });
  CloudLod lod(field);
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  int byDifference[6] = {0, 0, 0, 0, 0, 0};
  double worst = 0.0;
  for (const vec3 eye : {vec3(3.0f, 4.0f, 5.0f), vec3(-2.0f, 1.0f, 0.0f), vec3(10.0f, 8.0f, -3.0f)}) {
    for (bool morphing : {true, false}) {
      lod.update(eye, CloudLodParams{60.0f, 1.2f, morphing});
      const CloudMesh mesh = lod.mesh(eye, {}, -INFINITY);
      for (const CloudLeaf& leaf : mesh.leaves) {
        const float size = float(1 << leaf.level);
        for (int axis = 0; axis < 3; ++axis) {
          if (leaf.min[axis] + int(size) >= 32) continue;  // the lattice's outer face
          for (int s = 0; s < 24; ++s) {
            vec3 p = vec3(leaf.min);
            p[axis] += size;
            p[(axis + 1) % 3] += size * (0.02f + 0.96f * u01(rng));
            p[(axis + 2) % 3] += size * (0.02f + 0.96f * u01(rng));
            vec3 inside = p;
            inside[axis] -= 1e-3f;
            vec3 beyond = p;
            beyond[axis] += 1e-3f;
            const CloudLeaf* other = leafAt(mesh, beyond);
            ASSERT_NE(other, nullptr);
            ASSERT_EQ(leafAt(mesh, inside), &leaf);
            const int diff = std::abs(other->level - leaf.level);
            byDifference[std::min(diff, 5)]++;
            const double e = std::abs(double(leafValue(leaf, p)) - double(leafValue(*other, p)));
            worst = std::max(worst, e);
            ASSERT_LT(e, 1e-4) << "level " << leaf.level << " vs " << other->level;
          }
        }
      }
    }
  }
  std::printf("face samples by level difference: 0: %d, 1: %d, 2: %d, 3: %d, 4+: %d (largest jump %.2g)\n",
              byDifference[0], byDifference[1], byDifference[2], byDifference[3], byDifference[4] + byDifference[5], worst);
  for (int d = 1; d <= 3; ++d) EXPECT_GT(byDifference[d], 100) << "level difference " << d << " not exercised";
}

// The largest change of the rendered field at the lattice points between
// consecutive eyes along a straight flight through the cloud.
double largestStepChange(const std::shared_ptr<CloudField>& field, float step, bool morphing,
                         double* largestEventChange = nullptr, vec3 start = vec3(-20.0f, 9.0f, 6.0f),
                         vec3 end = vec3(50.0f, 7.0f, 26.0f)) {
  CloudLod lod(field);
  const glm::ivec3 n = field->dims();
  std::vector<float> previous;
  std::vector<uint8_t> previousRefined;
  double worst = 0.0;
  const int steps = int(glm::length(end - start) / step);
  for (int i = 0; i <= steps; ++i) {
    const vec3 eye = start + (end - start) * (float(i) / float(steps));
    lod.update(eye, CloudLodParams{40.0f, 2.0f, morphing});
    std::vector<float> values;
    // Every lattice point of odd coordinates: the non-corner vertices of unit cells' parents.
    for (int z = 1; z < n.z; z += 2)
      for (int y = 1; y < n.y; y += 2)
        for (int x = 1; x < n.x; x += 2) values.push_back(lod.evaluate(vec3(float(x), float(y), float(z))));
    const std::vector<uint8_t> refined = refinedSet(lod);
    if (!previous.empty()) {
      double change = 0.0;
      for (size_t k = 0; k < values.size(); ++k) change = std::max(change, double(std::abs(values[k] - previous[k])));
      worst = std::max(worst, change);
      if (largestEventChange && refined != previousRefined) *largestEventChange = std::max(*largestEventChange, change);
    }
    previous = std::move(values);
    previousRefined = refined;
  }
  return worst / field->maxDensity();
}

TEST(CloudLod, MorphingChangesTheFieldInProportionToTheStep) {
  auto field = makeField({33, 17, 33}, noiseField, noiseLight);
  const double coarse = largestStepChange(field, 2.0f, true), fine = largestStepChange(field, 0.5f, true);
  const double coarsePop = largestStepChange(field, 2.0f, false), finePop = largestStepChange(field, 0.5f, false);
  std::printf("largest per-vertex change per frame: morphing %.4f (step 2) -> %.4f (step 0.5); without %.4f -> %.4f\n",
              coarse, fine, coarsePop, finePop);
  EXPECT_LT(fine, 0.4 * coarse);        // about step-proportional (1/4 ideally)
  EXPECT_GT(finePop, 0.7 * coarsePop);  // without morphing, refinement pops whatever the step
  EXPECT_LT(fine, 0.5 * finePop);
}

// At the frame where a node is first refined its e' is ~0, so its new
// vertices start at the coarse tetrahedra's values: no jump at the event.
TEST(CloudLod, FieldIsContinuousAcrossRefinementEvents) {
  auto field = makeField({33, 17, 33}, noiseField, noiseLight);
  double withMorph = 0.0, without = 0.0;
  // A short flight near the cloud, in fine steps.
  const vec3 a(-6.0f, 9.0f, 8.0f), b(4.0f, 8.0f, 12.0f);
  largestStepChange(field, 0.05f, true, &withMorph, a, b);
  largestStepChange(field, 0.05f, false, &without, a, b);
  withMorph /= field->maxDensity();
  without /= field->maxDensity();
  std::printf("largest change at a refinement event (step 0.05): morphing %.5f, without %.5f\n", withMorph, without);
  EXPECT_LT(withMorph, 0.02);
  EXPECT_GT(without, 5.0 * withMorph);
}

// ---------------------------------------------------------------- lighting

TEST(CloudLighting, SingleScatteringMatchesBeerLambertInASlab) {
  auto field = makeField({17, 33, 17}, [](const vec3&) { return 1.0f; }, [](const vec3&) { return 0.0f; });
  const float ambient = 0.2f, sigma = 0.1f;
  lightCloudSingleScattering(*field, vec3(0.0f, 1.0f, 0.0f), ambient, sigma, 0.0f);
  for (int y = 0; y < 33; ++y) {
    const float expected = ambient + (1.0f - ambient) * std::exp(-sigma * float(32 - y));
    EXPECT_NEAR(field->light()[field->index(8, y, 8)], expected, 1e-5f) << y;
  }
}

TEST(CloudLighting, SingleScatteringFollowsTheTransmittanceTowardsTheSun) {
  // A blob lit obliquely: compare with a fine march towards the sun.
  auto field = makeField({33, 33, 33}, [](const vec3& p) { return std::exp(-glm::dot(p - 16.0f, p - 16.0f) / 60.0f); },
                         [](const vec3&) { return 0.0f; });
  const vec3 sun = glm::normalize(vec3(0.5f, 0.8f, -0.3f));
  const float sigma = 0.3f;
  lightCloudSingleScattering(*field, sun, 0.0f, sigma, 0.0f);
  double worst = 0.0;
  for (int z = 4; z < 29; z += 3)
    for (int y = 4; y < 29; y += 3)
      for (int x = 4; x < 29; x += 3) {
        double tau = 0.0;
        vec3 p{float(x), float(y), float(z)};
        const float dt = 0.02f;
        while (glm::all(glm::greaterThanEqual(p, vec3(0.0f))) && glm::all(glm::lessThanEqual(p, vec3(32.0f)))) {
          tau += double(sigma) * double(field->sampleDensity(p)) * dt;
          p += sun * dt;
        }
        worst = std::max(worst, std::abs(std::exp(-tau) - double(field->light()[field->index(x, y, z)])));
      }
  // Bilinear re-sampling of each slice diffuses the shadow a little.
  EXPECT_LT(worst, 0.05);
}

TEST(CloudLighting, PaperModelIsBrightOnTheSunSide) {
  auto field = makeField({33, 33, 33}, [](const vec3& p) { return std::exp(-glm::dot(p - 16.0f, p - 16.0f) / 40.0f); },
                         [](const vec3&) { return 0.0f; });
  lightCloudPaper(*field, vec3(0.0f, 1.0f, 0.0f), 0.25f);
  const float top = field->light()[field->index(16, 22, 16)], bottom = field->light()[field->index(16, 10, 16)];
  EXPECT_NEAR(top, 1.0f, 0.05f);
  EXPECT_NEAR(bottom, 0.25f, 0.05f);
  for (float g : field->light()) {
    EXPECT_GE(g, 0.25f - 1e-6f);
    EXPECT_LE(g, 1.0f + 1e-6f);
  }
}

}  // namespace
}  // namespace nimbus
