#include <gtest/gtest.h>

#include "nimbus/engine/image.h"
#include "test_support.h"

namespace nimbus {
namespace {

FrameImage gradient(int w, int h) {
  FrameImage img;
  img.resize(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      img.at(x, y) = vec3(float(x) / float(w), float(y) / float(h), 2.5f);
      img.depth[size_t(y * w + x)] = x == 0 ? kInfinity : float(x + y);
    }
  return img;
}

TEST(Image, DigestChangesWhenOnePixelChanges) {
  FrameImage a = gradient(16, 8), b = gradient(16, 8);
  EXPECT_EQ(imageDigest(a), imageDigest(b));
  b.at(7, 3).g = std::nextafter(b.at(7, 3).g, 1.0f);
  EXPECT_NE(imageDigest(a), imageDigest(b));
  FrameImage c = gradient(16, 8);
  c.depth[5] += 1.0f;
  EXPECT_NE(imageDigest(a), imageDigest(c));
  EXPECT_EQ(digestHex(0x1234u), "0000000000001234");
}

TEST(Image, ToneMapIsMonotoneAndBounded) {
  float previous = -1.0f;
  for (float x = 0.0f; x < 50.0f; x += 0.01f) {
    const float y = toneMapChannel(x, 1.0f);
    EXPECT_GE(y, previous);
    EXPECT_LE(y, 1.0f);
    previous = y;
  }
  EXPECT_EQ(toneMapChannel(0.0f, 1.0f), 0.0f);
  EXPECT_EQ(toneMapChannel(-3.0f, 1.0f), 0.0f);
  EXPECT_NEAR(toneMapChannel(INFINITY, 1.0f), 1.0f, 1e-6f);
  EXPECT_EQ(toneMapChannel(NAN, 1.0f), 0.0f);
}

TEST(Image, ExrKeepsLinearColourAndDepth) {
  const FrameImage a = gradient(32, 16);
  const auto dir = test::outputDir("image_exr");
  ASSERT_TRUE(writeExr(dir / "a.exr", a).ok());
  auto b = readExr(dir / "a.exr");
  ASSERT_TRUE(b.ok()) << b.error().format();
  EXPECT_EQ(b->color, a.color);
  EXPECT_EQ(b->depth, a.depth);
}

TEST(Image, PngIsTheToneMappedImage) {
  const FrameImage a = gradient(32, 16);
  const auto dir = test::outputDir("image_png");
  ASSERT_TRUE(writePng(dir / "a.png", a).ok());
  auto b = readRgb8(dir / "a.png");
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->pixels, toneMap(a));
  EXPECT_FALSE(writeImage(dir / "a.bmpx", a).ok());
  EXPECT_FALSE(writePng("/no/such/folder/a.png", a).ok());
}

}  // namespace
}  // namespace nimbus
