// Gradient estimators of paper 000 (Sec. 4.4): the 4D linear regression is
// exact for linear fields, reduces to central differences with the
// 6-neighbour weights, and beats central differences on a binary sphere.
// Also the private 8-wide helpers of volumes/src/simd.h that the DVR kernels
// read: the gradient samplers (float and packed) and the shaded kernels'
// transmittance and opacity (VolumeSimd).
#include <gtest/gtest.h>

#include "nimbus/content/phantoms.h"
#include "nimbus/volumes/gradients.h"
#include "simd.h"  // volumes/src: the private 8-wide helpers

#include <cstring>
#include <random>

namespace nimbus {
namespace {

// The 8-wide samples the DVR kernel reads (volumes/src/simd.h) have the
// scalar samplers' bits: simd::sampleGradients against
// GradientVolume::sampleGradient (central differences as floats and
// packed, and the regression's gradients), simd::trilinear against
// VolumeGrid::sample. The points cover
// the grid and beyond it (clamped), cell corners and faces included. The
// positive control: many lanes have a non-zero gradient (27 % measured; the
// rest lie outside the phantom or in its flat regions), so equal bits are
// not equal zeros.
TEST(Gradients, EightWideSamplesHaveTheScalarBits) {
  auto grid = makeSheppLogan(24);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-2.0f, 25.0f);
  int nonZero = 0, lanes = 0;
  for (const auto& [e, packed] : std::vector<std::pair<GradientEstimator, bool>>{
           {GradientEstimator::CentralDifferences, false}, {GradientEstimator::CentralDifferences, true}, {GradientEstimator::Regression3, false}}) {
    auto g = computeGradients(*grid, e, packed);
    ASSERT_EQ(g->packed.empty(), !packed);
    for (int n = 0; n < 4000; ++n) {
      alignas(32) float x[8], y[8], z[8];
      for (int k = 0; k < 8; ++k) {
        x[k] = u(rng), y[k] = u(rng), z[k] = u(rng);
        if (n % 4 == 1) x[k] = std::round(x[k]);  // on cell faces
        if (n % 4 == 2) x[k] = std::round(x[k]), y[k] = std::round(y[k]), z[k] = std::round(z[k]);  // corners
      }
      const __m256 px = _mm256_load_ps(x), py = _mm256_load_ps(y), pz = _mm256_load_ps(z);
      __m256 gv[3];
      simd::sampleGradients(*g, px, py, pz, gv);
      alignas(32) float out[3][8], v[8];
      for (int c = 0; c < 3; ++c) _mm256_store_ps(out[c], gv[c]);
      _mm256_store_ps(v, simd::trilinear(*grid, px, py, pz));
      for (int k = 0; k < 8; ++k) {
        const vec3 p(x[k], y[k], z[k]);
        const vec3 expected = g->sampleGradient(p);
        const vec3 got(out[0][k], out[1][k], out[2][k]);
        ASSERT_EQ(std::memcmp(&expected, &got, sizeof(vec3)), 0) << int(e) << " packed " << packed << " at " << p.x << "," << p.y << "," << p.z;
        const float s = grid->sample(p);
        ASSERT_EQ(std::memcmp(&s, &v[k], sizeof(float)), 0) << "value at " << p.x << "," << p.y << "," << p.z;
        nonZero += expected != vec3(0.0f);
        ++lanes;
      }
    }
  }
  EXPECT_GT(nonZero, lanes / 5);
}

// Packed central differences (16-bit components) against the floats, on
// a CT-like phantom with 8-bit values: every component within half a step
// (the value range / 32767 / 2) of its float, in half the memory. The
// positive control: the packed ones are not the floats (most differ).
TEST(Gradients, PackedCentralDifferencesAreWithinHalfAStep) {
  auto grid = makeTemporalBonePhantom(glm::ivec3(64, 64, 32));
  const auto floats = computeGradients(*grid, GradientEstimator::CentralDifferences, false);
  const auto packed = computeGradients(*grid, GradientEstimator::CentralDifferences, true);
  ASSERT_TRUE(packed->gradient.empty());
  const float step = (grid->maxValue() - grid->minValue()) / 32767.0f;
  EXPECT_EQ(packed->packedScale, step);
  double worst = 0.0;
  size_t differ = 0, nonZero = 0;
  for (size_t i = 0; i < grid->voxelCount(); ++i) {
    const vec3 a = packed->at(i), b = floats->gradient[i];
    for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(a[c] - b[c])));
    differ += a != b;
    nonZero += b != vec3(0.0f);
  }
  std::printf("packed gradients: largest difference %.3g of a step %.3g; %zu of %zu non-zero voxels differ\n", worst,
              double(step), differ, nonZero);
  EXPECT_LE(worst, 0.5 * step * (1.0 + 1e-5));
  EXPECT_GT(differ, nonZero / 2);
  EXPECT_LT(double(packed->bytes()), 0.52 * double(floats->bytes()));
  EXPECT_NEAR(packed->maxMagnitude, floats->maxMagnitude, step);
}

TEST(Gradients, ExactForLinearFields) {
  const vec3 slope(0.3f, -0.2f, 0.5f);
  auto grid = makeLinearField(17, slope);
  // The field is slope . p over [-1, 1]^3: per voxel step the gradient is slope * 2 / 16.
  const vec3 expected = slope * (2.0f / 16.0f);
  for (auto e : {GradientEstimator::CentralDifferences, GradientEstimator::Regression3, GradientEstimator::Regression5}) {
    auto g = computeGradients(*grid, e);
    for (int z = 2; z < 15; ++z)
      for (int y = 2; y < 15; ++y)
        for (int x = 2; x < 15; ++x) {
          const vec3 d = g->gradient[g->index(x, y, z)] - expected;
          ASSERT_LT(glm::length(d), 1e-5f) << int(e) << " at " << x << "," << y << "," << z;
          if (!g->filtered.empty()) {
            ASSERT_NEAR(g->filtered[g->index(x, y, z)], grid->at(x, y, z), 1e-5f);  // D = f(0)
          }
        }
  }
}

TEST(Gradients, RegressionWithFaceWeightsIsCentralDifferences) {
  auto grid = makeSheppLogan(24);
  const std::vector<RegressionTap> faces = {{{1, 0, 0}, 1}, {{-1, 0, 0}, 1}, {{0, 1, 0}, 1},
                                            {{0, -1, 0}, 1}, {{0, 0, 1}, 1}, {{0, 0, -1}, 1}};
  auto r = computeRegression(*grid, faces);
  auto cd = computeGradients(*grid, GradientEstimator::CentralDifferences);
  for (int z = 1; z < 23; ++z)
    for (int y = 1; y < 23; ++y)
      for (int x = 1; x < 23; ++x)
        ASSERT_LT(glm::length(r->gradient[r->index(x, y, z)] - cd->gradient[cd->index(x, y, z)]), 1e-6f);
}

TEST(Gradients, RegressionBeatsCentralDifferencesOnABinarySphere) {
  // 000's binary sphere: 1 inside radius 0.7 (of the [-1, 1] cube), 0 outside.
  const int n = 32;
  auto grid = VolumeGrid::create(glm::ivec3(n), vec3(1.0f), VoxelType::UInt8, "binary sphere").value();
  auto pos = [&](int x, int y, int z) { return vec3(x, y, z) * (2.0f / float(n - 1)) - 1.0f; };
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) grid->at(x, y, z) = glm::length(pos(x, y, z)) < 0.7f ? 1.0f : 0.0f;
  grid->finalize();
  auto meanAngle = [&](GradientEstimator e) {
    auto g = computeGradients(*grid, e);
    double sum = 0.0;
    int count = 0;
    for (int z = 2; z < n - 2; ++z)
      for (int y = 2; y < n - 2; ++y)
        for (int x = 2; x < n - 2; ++x) {
          const float r = glm::length(pos(x, y, z));
          if (std::abs(r - 0.7f) > 0.08f) continue;  // voxels near the surface
          const vec3 v = g->gradient[g->index(x, y, z)];
          if (glm::length(v) < 1e-6f) continue;
          const vec3 truth = -glm::normalize(pos(x, y, z));  // the value grows inwards
          sum += std::acos(std::clamp(double(glm::dot(glm::normalize(v), truth)), -1.0, 1.0));
          ++count;
        }
    return sum / count;
  };
  const double cd = meanAngle(GradientEstimator::CentralDifferences);
  const double r3 = meanAngle(GradientEstimator::Regression3);
  const double r5 = meanAngle(GradientEstimator::Regression5);
  RecordProperty("mean_angle_deg_central", std::to_string(cd * 180 / M_PI));
  RecordProperty("mean_angle_deg_regression3", std::to_string(r3 * 180 / M_PI));
  RecordProperty("mean_angle_deg_regression5", std::to_string(r5 * 180 / M_PI));
  EXPECT_LT(r3, cd);
  EXPECT_LT(r5, r3);
}

TEST(Gradients, RegressionInterpolation) {
  auto grid = makeSheppLogan(20);
  auto g = computeGradients(*grid, GradientEstimator::Regression3);
  // w1 = 1 is trilinear interpolation of D.
  VolumeGrid d = *grid;
  d.values() = g->filtered;
  for (const vec3 p : {vec3(3.3f, 7.1f, 9.9f), vec3(10.5f, 10.5f, 10.5f), vec3(1.0f, 2.0f, 3.0f)}) {
    EXPECT_NEAR(g->sampleRegression(p, 1.0f), d.sample(p), 1e-5f);
  }
  // At voxel centres the plane equations all agree with D, whatever w1.
  EXPECT_NEAR(g->sampleRegression(vec3(5, 6, 7), 0.0f), g->filtered[g->index(5, 6, 7)], 1e-5f);
  // For a linear field the plane interpolation (w1 = 0) is exact everywhere.
  auto lin = makeLinearField(12, vec3(1, 2, 3));
  auto gl = computeGradients(*lin, GradientEstimator::Regression3);
  const vec3 p(4.25f, 5.5f, 6.75f);
  const vec3 cube = p * (2.0f / 11.0f) - 1.0f;
  EXPECT_NEAR(gl->sampleRegression(p, 0.0f), glm::dot(vec3(1, 2, 3), cube), 1e-4f);
}

// The shaded kernels' transmittance and opacity (simd::expNegative,
// oneMinusExpNegative: the chunked kernel 8 at a time, the batch's scalar
// loop one at a time) against the library's exp and expm1 in double, over
// every 97th float of [0, 88] optical depths. Measured: relative errors of
// at most 2.2e-7 (transmittance, where it is above 1e-30) and 5.2e-7
// (opacity: the series below 1/16, 1 - exp above). The tolerances are
// about twice that. The one-value versions give the lanes' bits.
TEST(VolumeSimd, ShadedTransmittanceAndOpacityAreAccurate) {
  double worstT = 0.0, worstA = 0.0;
  size_t checked = 0;
  uint32_t bits;
  const float top = 88.0f;
  std::memcpy(&bits, &top, 4);
  for (uint32_t b = 0; b <= bits; b += 97) {
    float tau;
    std::memcpy(&tau, &b, 4);
    const double exactT = std::exp(-double(tau)), exactA = -std::expm1(-double(tau));
    const float t = simd::expNegative(-tau), a = simd::oneMinusExpNegative(tau);
    if (exactT > 1e-30) worstT = std::max(worstT, std::abs(double(t) - exactT) / exactT);
    if (exactA > 0.0) worstA = std::max(worstA, std::abs(double(a) - exactA) / exactA);
    alignas(32) float lanes[8];
    _mm256_store_ps(lanes, simd::oneMinusExpNegative(_mm256_set1_ps(tau)));
    ASSERT_EQ(std::memcmp(&lanes[7], &a, 4), 0) << tau;
    ++checked;
  }
  std::printf("transmittance: relative error %.3g; opacity: %.3g (%zu optical depths)\n", worstT, worstA, checked);
  EXPECT_LT(worstT, 4.5e-7);
  EXPECT_LT(worstA, 1.1e-6);
  EXPECT_EQ(simd::oneMinusExpNegative(0.0f), 0.0f);
  EXPECT_GT(checked, size_t(1) << 23);
}

}  // namespace
}  // namespace nimbus
