// Binary shear-warp (paper 000, Sec. 4.1) against its brute-force
// counterparts: first-set-bit search, incremental shear against a rebuild,
// exact skipping against compositing every slice, and the whole image
// against an orthographic ray caster.
#include <gtest/gtest.h>

#include <bit>
#include <random>

#include "nimbus/content/phantoms.h"
#include "nimbus/volumes/shear_warp.h"

namespace nimbus {
namespace {

std::shared_ptr<TransferFunction> tfFor(const VolumeGrid& g) {
  return std::make_shared<TransferFunction>(
      transferFunctionPreset("ct-soft-tissue")->rescaled(0, 1, g.minValue(), g.maxValue()));
}

TEST(ShearWarp, FirstSliceMatchesAScan) {
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 20000; ++trial) {
    uint64_t words[3];
    for (uint64_t& w : words) {
      w = rng();
      const int sparsity = int(rng() % 5);
      for (int s = 0; s < sparsity; ++s) w &= rng();  // sparse words too
      if (rng() % 4 == 0) w = 0;
    }
    if (trial < 256) words[0] = uint64_t(trial) << (8 * (trial % 8)), words[1] = words[2] = 0;  // every byte value
    for (bool low : {true, false}) {
      int expected = -1;
      for (int n = 0; n < 192 && expected < 0; ++n) {
        const int k = low ? n : 191 - n;
        if (words[k / 64] >> (k % 64) & 1) expected = k;
      }
      ASSERT_EQ(BinaryShearWarp::firstSlice(words, 3, low), expected);
    }
  }
}

TEST(ShearWarp, IncrementalShearEqualsRebuild) {
  auto grid = makeSheppLogan(40);
  BinaryShearWarp sw(grid, tfFor(*grid), 0.005f);
  // Turn about y in small steps, keeping z principal.
  vec3 d(0.0f, 0.0f, 1.0f);
  auto dirAt = [](float deg) { return vec3(std::sin(glm::radians(deg)), 0.2f * std::sin(glm::radians(deg)), std::cos(glm::radians(deg))); };
  ASSERT_FALSE(sw.applyShear(sw.shearFor(d)));  // first: from scratch
  const size_t bits = sw.setBits(2);
  size_t incremental = 0;
  for (float deg = 0.0f; deg <= 40.0f; deg += 1.0f) {
    const auto s = sw.shearFor(dirAt(deg));
    incremental += sw.applyShear(s) ? 1 : 0;
    ASSERT_EQ(sw.shearedMask(), sw.shearedFromScratch(s)) << deg;
    size_t count = 0;
    for (uint64_t w : sw.shearedMask()) count += size_t(std::popcount(w));
    ASSERT_EQ(count, bits) << "no bit is lost or duplicated";
  }
  EXPECT_GT(incremental, 30u) << "small turns must shear incrementally";
  // Back to the start: the original mask again.
  for (float deg = 40.0f; deg >= 0.0f; deg -= 1.0f) sw.applyShear(sw.shearFor(dirAt(deg)));
  EXPECT_EQ(sw.shearedMask(), sw.shearedFromScratch(sw.shearFor(dirAt(0.0f))));
}

TEST(ShearWarp, MaskCoversEveryVisibleSample) {
  auto grid = makeSheppLogan(24);
  auto tf = tfFor(*grid);
  BinaryShearWarp sw(grid, tf, 0.005f);
  const auto s = sw.shearFor(vec3(0, 0, 1));  // axis z, no shear
  sw.applyShear(s);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0f, 23.0f);
  for (int i = 0; i < 20000; ++i) {
    const vec3 p(u(rng), u(rng), std::floor(u(rng)));
    if (tf->extinction(grid->sample(p)) <= 0.0) continue;
    const int cx = std::min(int(p.x), 22), cy = std::min(int(p.y), 22), k = int(p.z);
    const size_t col = (size_t(cy + s.origin.y) * size_t(s.width) + size_t(cx + s.origin.x)) * 1;
    ASSERT_TRUE(sw.shearedMask()[col] >> k & 1) << "a visible sample in an unmarked cell";
  }
}

TEST(ShearWarp, SkippingIsLossless) {
  auto grid = makeSheppLogan(40);
  BinaryShearWarp sw(grid, tfFor(*grid), 0.005f);
  OrthoView v;
  v.direction = glm::normalize(vec3(0.3f, -0.2f, -1.0f));
  v.pixelSize = 0.25f / 64.0f;
  v.width = v.height = 64;
  for (auto shading : {ShearWarpShading::Blend, ShearWarpShading::FirstHitShaded}) {
    const ShearWarpImage skipped = sw.render(v, shading, true, 0.0f);
    const ShearWarpImage every = sw.render(v, shading, false, 0.0f);
    EXPECT_EQ(skipped.color, every.color);
    EXPECT_EQ(skipped.alpha, every.alpha);
    // Positive control: the masks skipped slice samples.
    std::printf("shear-warp, shading %d: %llu of %llu samples\n", int(shading), static_cast<unsigned long long>(skipped.samples),
                static_cast<unsigned long long>(every.samples));
    EXPECT_GT(every.samples, 0u);
    EXPECT_LT(double(skipped.samples), 0.9 * double(every.samples)) << "the masks skipped nothing";
  }
}

TEST(ShearWarp, MatchesAnOrthographicRayCaster) {
  // A smooth field and TF: the warp's bilinear resampling of composited
  // rays is then the only difference (sharp edges would dominate the error).
  auto grid = makeTorusPhantom(64);
  auto tf = std::make_shared<TransferFunction>(
      TransferFunction::create({{-1.0, {0.2f, 0.4f, 1.0f}}, {1.0, {1.0f, 0.8f, 0.3f}}}, {{-0.2, 0.0}, {1.0, 0.6}}).value());
  BinaryShearWarp sw(grid, tf, 0.004f);
  for (const vec3 d : {vec3(0, 0, -1), vec3(0.4f, 0.1f, -1.0f), vec3(1.0f, 0.3f, 0.5f), vec3(-0.2f, -1.0f, 0.6f)}) {
    OrthoView v;
    v.direction = glm::normalize(d);
    v.up = std::abs(v.direction.y) > 0.9f ? vec3(0, 0, 1) : vec3(0, 1, 0);
    v.pixelSize = 0.3f / 96.0f;
    v.width = v.height = 96;
    for (auto shading : {ShearWarpShading::Blend, ShearWarpShading::FirstHitShaded}) {
      const ShearWarpImage a = sw.render(v, shading, true, 0.0f);
      const ShearWarpImage b = sw.rayCast(v, shading);
      double sum = 0.0;
      size_t far = 0;
      for (size_t i = 0; i < a.color.size(); ++i) {
        const vec3 e = a.color[i] - b.color[i];
        sum += glm::dot(e, e) / 3.0;
        if (glm::length(e) > 0.1f) ++far;
      }
      const double rmse = std::sqrt(sum / double(a.color.size()));
      // The warp resamples the composited intermediate image bilinearly:
      // small errors, largest at sharp edges.
      RecordProperty("rmse_" + std::to_string(int(shading)), std::to_string(rmse));
      EXPECT_LT(rmse, 0.02) << "direction " << d.x << "," << d.y << "," << d.z << " shading " << int(shading);
      EXPECT_LT(double(far) / double(a.color.size()), 0.02);
    }
  }
}

}  // namespace
}  // namespace nimbus
