// Golden images: small renders of named scenes compared with stored
// references, with a per-channel tolerance and a maximum fraction of failing
// pixels stored beside each reference (<name>.json).
//
// On failure the test writes reference, output and difference images to
// build/test-output/golden/<name>/. To regenerate the references after an
// intended change, run:
//     NIMBUS_UPDATE_GOLDEN=1 ctest --test-dir build -L golden
// and review the new PNGs in tests/golden/ before committing them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include <nlohmann/json.hpp>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "test_support.h"

namespace nimbus {
namespace {

struct GoldenCase {
  std::string name;   // reference file stem in tests/golden
  std::string scene;  // built-in scene
  int width, height;
  double time;
};

struct Tolerance {
  int channel = 0;
  double maxFailingFraction = 0.0;
};

Tolerance readTolerance(const std::filesystem::path& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in) << "missing tolerance file " << file;
  Tolerance t;
  if (!in) return t;
  const auto j = nlohmann::json::parse(in);
  t.channel = j.at("channelTolerance").get<int>();
  t.maxFailingFraction = j.at("maxFailingFraction").get<double>();
  return t;
}

class Golden : public ::testing::TestWithParam<GoldenCase> {};

TEST_P(Golden, MatchesReference) {
  const GoldenCase& c = GetParam();
  Result<Registry> scene = makeBuiltinScene(c.scene);
  ASSERT_TRUE(scene.ok());
  auto engine = createEngine(std::move(scene).value());
  const FrameImage image = test::renderFrame(*engine, c.width, c.height, c.time);
  const Rgb8Image output{c.width, c.height, toneMap(image)};
  const auto goldenDir = test::sourceDir() / "tests" / "golden";
  const auto referenceFile = goldenDir / (c.name + ".png");

  if (std::getenv("NIMBUS_UPDATE_GOLDEN")) {
    ASSERT_TRUE(writeRgb8(referenceFile, output).ok());
    if (!std::filesystem::exists(goldenDir / (c.name + ".json"))) {
      test::writeFile(goldenDir / (c.name + ".json"), R"({"channelTolerance": 6, "maxFailingFraction": 0.002})" "\n");
    }
    GTEST_SKIP() << "updated " << referenceFile;
  }

  const Tolerance tol = readTolerance(goldenDir / (c.name + ".json"));
  Result<Rgb8Image> reference = readRgb8(referenceFile);
  ASSERT_TRUE(reference.ok()) << reference.error().format();
  ASSERT_EQ(reference->width, c.width);
  ASSERT_EQ(reference->height, c.height);

  Rgb8Image diff{c.width, c.height, std::vector<uint8_t>(output.pixels.size())};
  size_t failing = 0;
  int worst = 0;
  for (size_t p = 0; p < size_t(c.width) * size_t(c.height); ++p) {
    int pixelWorst = 0;
    for (int k = 0; k < 3; ++k) {
      const int d = std::abs(int(output.pixels[p * 3 + k]) - int(reference->pixels[p * 3 + k]));
      pixelWorst = std::max(pixelWorst, d);
      diff.pixels[p * 3 + k] = uint8_t(std::min(255, d * 8));
    }
    worst = std::max(worst, pixelWorst);
    if (pixelWorst > tol.channel) ++failing;
  }
  const double fraction = double(failing) / double(c.width * c.height);
  if (fraction > tol.maxFailingFraction) {
    const auto out = test::outputDir("golden/" + c.name);
    EXPECT_TRUE(writeRgb8(out / "reference.png", *reference).ok());
    EXPECT_TRUE(writeRgb8(out / "output.png", output).ok());
    EXPECT_TRUE(writeRgb8(out / "difference.png", diff).ok());
    ADD_FAILURE() << c.name << ": " << failing << " pixels (" << fraction * 100 << "%) differ by more than "
                  << tol.channel << " (worst " << worst << "); allowed " << tol.maxFailingFraction * 100
                  << "%. Images in " << out;
  }
}

INSTANTIATE_TEST_SUITE_P(Scenes, Golden,
                         ::testing::Values(GoldenCase{"default_scene_t0", "default", 256, 144, 0.0},
                                           GoldenCase{"default_scene_t9", "default", 256, 144, 9.0},
                                           GoldenCase{"media_overlap", "media-overlap", 96, 72, 0.0},
                                           GoldenCase{"cloud_outside", "cloud-outside", 160, 100, 0.0},
                                           GoldenCase{"clouds_t14", "clouds", 192, 108, 14.0}),
                         [](const auto& param) { return param.param.name; });

}  // namespace
}  // namespace nimbus
