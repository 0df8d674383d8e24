#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>

#include "nimbus/engine/math.h"
#include "nimbus/engine/simd.h"
#include "nimbus/engine/view.h"

namespace nimbus {
namespace {

TEST(Math, RayBoxSlabs) {
  const Aabb box{vec3(-1.0f), vec3(1.0f)};
  float t0, t1;
  ASSERT_TRUE(intersectAabb(Ray{vec3(0, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
  EXPECT_FLOAT_EQ(t0, 4.0f);
  EXPECT_FLOAT_EQ(t1, 6.0f);
  // Inside: starts at tMin.
  ASSERT_TRUE(intersectAabb(Ray{vec3(0.5f, 0, 0), vec3(1, 0, 0)}, box, 0.1f, 100.0f, t0, t1));
  EXPECT_FLOAT_EQ(t0, 0.1f);
  EXPECT_FLOAT_EQ(t1, 0.5f);
  // Miss, and behind.
  EXPECT_FALSE(intersectAabb(Ray{vec3(3, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
  EXPECT_FALSE(intersectAabb(Ray{vec3(0, 0, 5), vec3(0, 0, 1)}, box, 0.0f, 100.0f, t0, t1));
  // Axis-parallel ray exactly on a face plane (0 * inf would be NaN).
  EXPECT_TRUE(intersectAabb(Ray{vec3(1.0f, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
  EXPECT_FALSE(intersectAabb(Ray{vec3(1.0001f, 0, 5), vec3(0, 0, -1)}, box, 0.0f, 100.0f, t0, t1));
}

TEST(Math, TransformedBoxBoundsTheCorners) {
  const Aabb b = transformAabb(glm::mat4_cast(glm::angleAxis(glm::radians(45.0f), vec3(0, 1, 0))),
                               Aabb{vec3(-1.0f), vec3(1.0f)});
  EXPECT_NEAR(b.max.x, std::sqrt(2.0f), 1e-5f);
  EXPECT_NEAR(b.max.y, 1.0f, 1e-6f);
}

// The first lane where an 8-wide function's bits differ from the
// library's on the 8 floats x ("" when none; NaN in, NaN out), counting the
// lanes compared in `checked`.
template <class Wide, class Library>
std::string firstDifference(Wide wide, Library library, const float (&x)[8], uint64_t& checked) {
  alignas(32) float y[8];
  _mm256_store_ps(y, wide(_mm256_loadu_ps(x)));
  for (int k = 0; k < 8; ++k) {
    const float e = library(x[k]);
    const bool same = std::isnan(x[k]) ? std::isnan(y[k]) : std::memcmp(&e, &y[k], sizeof(float)) == 0;
    if (!same) {
      std::ostringstream o;
      o << std::hexfloat << "x = " << x[k] << ": " << e << " against " << y[k];
      return o.str();
    }
    ++checked;
  }
  return "";
}

// ... on every 61st float from -0 down to the float whose bits are `lowest`.
template <class Wide, class Library>
std::string firstDifferenceDownTo(uint32_t lowest, Wide wide, Library library, uint64_t& checked) {
  for (uint32_t bits = 0x80000000u; bits <= lowest - 8 * 61; bits += 8 * 61) {
    float x[8];
    for (uint32_t k = 0; k < 8; ++k) {
      const uint32_t b = bits + k * 61;
      std::memcpy(&x[k], &b, sizeof(float));
    }
    if (std::string d = firstDifference(wide, library, x, checked); !d.empty()) return d;
  }
  return "";
}

// simd::expExact8 has std::exp's bits: every 61st float of [-87, 0] (18
// million; a sweep of all 1.1e9 of them found no difference), the ends of
// the range, and the lanes handed to std::exp (below -87, above 0, NaN).
TEST(Math, EightWideExpHasTheLibraryBits) {
  const auto wide = [](__m256 x) { return simd::expExact8(x); };
  const auto library = [](float x) { return std::exp(x); };
  uint64_t checked = 0;
  EXPECT_EQ(firstDifferenceDownTo(0xC2AE0000u, wide, library, checked), "");  // down to -87
  const float ends[8] = {-0.0f, 0.0f, -87.0f, -1e-30f, -0x1.f8cbb2p+5f, -1e-3f, -0.6931472f, -20.0f};
  EXPECT_EQ(firstDifference(wide, library, ends, checked), "");
  const float outside[8] = {-87.5f, -100.0f, -104.0f, 0.5f, -std::numeric_limits<float>::infinity(),
                            std::numeric_limits<float>::quiet_NaN(), -1.0f, 3.0f};
  EXPECT_EQ(firstDifference(wide, library, outside, checked), "");
  EXPECT_GT(checked, uint64_t(18'000'000));
  // The table: 2^(i/32) to the nearest double (checked in long double), less i << 47.
  for (int i = 0; i < 32; ++i) {
    const uint64_t bitsOf = simd::kExp2Steps[i] + (uint64_t(i) << 47);
    double v;
    std::memcpy(&v, &bitsOf, sizeof(double));
    const long double exact = exp2l((long double)i / 32.0L);
    const double ulp = std::nextafter(v, 2.0) - v;
    EXPECT_LE(std::abs((long double)v - exact), 0.5L * (long double)ulp) << i;
  }
}

TEST(CameraView, RaysThroughCornersAndCentre) {
  CameraView v;
  v.width = 200;
  v.height = 100;
  v.verticalFovRadians = glm::radians(60.0f);
  const Ray centre = v.ray(100.0f, 50.0f);
  EXPECT_NEAR(glm::length(centre.direction - vec3(0, 0, -1)), 0.0f, 1e-6f);
  const Ray top = v.ray(100.0f, 0.0f);
  EXPECT_NEAR(std::atan2(top.direction.y, -top.direction.z), glm::radians(30.0f), 1e-5f);
  const Ray left = v.ray(0.0f, 50.0f);
  EXPECT_NEAR(-left.direction.x / -left.direction.z, 2.0f * std::tan(glm::radians(30.0f)), 1e-5f);
  EXPECT_NEAR(v.nearT(top.direction), v.nearPlane / std::cos(glm::radians(30.0f)), 1e-6f);
}

}  // namespace
}  // namespace nimbus
