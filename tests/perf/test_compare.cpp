// `nimbus compare` on synthetic runs: the same distribution is "same", a
// 20 % shift is "slower" (or "faster"), the threshold is respected; runs
// round-trip through JSON; changed pictures warn; digests see one pixel.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nimbus/engine/image.h"
#include "nimbus/perf/run.h"

namespace nimbus {
namespace {

// Frame times along a path (a content-dependent shape) times log-normal noise.
RunRecord synthetic(double scale, uint64_t seed, double noise = 0.04, int runs = 5, int frames = 40) {
  RunRecord r;
  r.cpu = "test cpu";
  r.threads = 2;
  r.scene = "builtin:test";
  r.sceneDigest = r.pathDigest = "x";
  r.width = 64;
  r.height = 36;
  r.runs = runs;
  r.frames = frames;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  for (int k = 0; k < runs; ++k)
    for (int f = 0; f < frames; ++f) {
      RunSample s;
      s.run = k;
      s.frame = f;
      s.time = 0.1 * f;
      s.digest = uint64_t(f) * 977u;
      const double shape = 20.0 + 8.0 * std::sin(0.3 * f);
      s.ms["extract"] = 2.0 * std::exp(n(rng));
      s.ms["render/surfaces/trace"] = scale * shape * std::exp(n(rng));
      s.ms["frame"] = s.ms["extract"] + s.ms["render/surfaces/trace"] + 1.0;
      s.ms["update/tiny"] = 0.01;
      r.samples.push_back(s);
    }
  return r;
}

const EntryComparison& entry(const Comparison& c, const std::string& name) {
  for (const EntryComparison& e : c.entries)
    if (e.entry == name) return e;
  ADD_FAILURE() << "no entry " << name;
  return c.entries.front();
}

TEST(Compare, SameDistributionIsSame) {
  int same = 0;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    const Comparison c = compareRuns(synthetic(1.0, 2 * seed + 1), synthetic(1.0, 2 * seed + 2));
    same += entry(c, "frame").verdict == Verdict::Same && !c.regression();
    EXPECT_EQ(entry(c, "update/tiny").verdict, Verdict::Same);
    EXPECT_TRUE(entry(c, "update/tiny").tiny);
  }
  EXPECT_GE(same, 19) << "false alarms on samples of one distribution";
}

TEST(Compare, TwentyPercentShiftIsSlowerOrFaster) {
  for (uint64_t seed = 0; seed < 10; ++seed) {
    const Comparison slower = compareRuns(synthetic(1.0, 100 + seed), synthetic(1.2, 200 + seed));
    EXPECT_EQ(entry(slower, "render/surfaces/trace").verdict, Verdict::Slower);
    EXPECT_EQ(entry(slower, "frame").verdict, Verdict::Slower);
    EXPECT_EQ(entry(slower, "extract").verdict, Verdict::Same) << "an unchanged system stays the same";
    EXPECT_NEAR(entry(slower, "render/surfaces/trace").median.estimate, 0.2, 0.05);
    EXPECT_LT(entry(slower, "render/surfaces/trace").median.low, 0.2);
    EXPECT_GT(entry(slower, "render/surfaces/trace").median.high, 0.2);
    EXPECT_TRUE(slower.regression());
    const Comparison faster = compareRuns(synthetic(1.2, 300 + seed), synthetic(1.0, 400 + seed));
    EXPECT_EQ(entry(faster, "render/surfaces/trace").verdict, Verdict::Faster);
    EXPECT_FALSE(faster.regression());
  }
}

TEST(Compare, ThresholdIsRespected) {
  CompareOptions loose;
  loose.threshold = 0.30;
  const Comparison c = compareRuns(synthetic(1.0, 5), synthetic(1.2, 6), loose);
  EXPECT_EQ(entry(c, "render/surfaces/trace").verdict, Verdict::Same) << "20 % is within a 30 % threshold";
  EXPECT_FALSE(c.regression());
  CompareOptions strict;
  strict.threshold = 0.05;
  EXPECT_TRUE(compareRuns(synthetic(1.0, 5), synthetic(1.2, 6), strict).regression());
  // A 3 % shift is below a 5 % threshold even when it is significant.
  const Comparison small = compareRuns(synthetic(1.0, 7, 0.005), synthetic(1.03, 8, 0.005), strict);
  EXPECT_EQ(entry(small, "render/surfaces/trace").verdict, Verdict::Same);
}

TEST(Compare, NoisierRunsGiveWiderIntervals) {
  const Comparison quiet = compareRuns(synthetic(1.0, 9, 0.01), synthetic(1.0, 10, 0.01));
  const Comparison noisy = compareRuns(synthetic(1.0, 9, 0.10), synthetic(1.0, 10, 0.10));
  const auto width = [](const EntryComparison& e) { return e.median.high - e.median.low; };
  EXPECT_GT(width(entry(noisy, "render/surfaces/trace")), 3.0 * width(entry(quiet, "render/surfaces/trace")));
}

TEST(Compare, JsonRoundTripAndPictureWarning) {
  RunRecord a = synthetic(1.0, 11);
  describeMachineAndBuild(a);
  auto b = parseRunJson(toJson(a), "a.json");
  ASSERT_TRUE(b.ok()) << b.error().format();
  EXPECT_EQ(b->samples.size(), a.samples.size());
  EXPECT_EQ(b->revision, a.revision);
  EXPECT_EQ(b->samples[7].digest, a.samples[7].digest);
  EXPECT_DOUBLE_EQ(b->samples[7].ms.at("frame"), a.samples[7].ms.at("frame"));
  EXPECT_TRUE(compareRuns(a, *b).warnings.empty());
  RunRecord changed = a;
  changed.samples[3].digest ^= 1;  // run 0, frame 3
  const Comparison c = compareRuns(a, changed);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("pictures differ in 1 of 40 frames (first: frame 3)"), std::string::npos);
  EXPECT_NE(formatComparison(c, 0.05).find("warning: the pictures differ"), std::string::npos);
  EXPECT_NE(comparisonSvg(a, changed, c).find("<polyline"), std::string::npos);
}

TEST(Compare, WarnsWhenTheMachineItselfDrifted) {
  RunRecord a = synthetic(1.0, 21), b = synthetic(1.0, 22);
  a.calibration = {10.0, 10.2, 9.9};
  b.calibration = {10.1, 10.0, 10.0};
  EXPECT_TRUE(compareRuns(a, b).warnings.empty());
  b.calibration = {13.0, 13.1, 12.9};
  const Comparison c = compareRuns(a, b);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("the machine itself ran +30% slower"), std::string::npos) << c.warnings[0];
  auto back = parseRunJson(toJson(b), "b.json");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->calibration, b.calibration);
}

TEST(Compare, BadRunFilesAreErrors) {
  EXPECT_NE(parseRunJson("{", "x.json").error().format().find("line 1, column 2: syntax error"), std::string::npos);
  EXPECT_NE(parseRunJson("{\"format\": \"other\"}", "x.json").error().format().find("not a `nimbus bench` run"),
            std::string::npos);
  RunRecord a = synthetic(1.0, 1, 0.01, 1, 2);
  std::string text = toJson(a);
  text.replace(text.find("\"frame\": 1"), 10, "\"frame\": 9");
  EXPECT_NE(parseRunJson(text, "x.json").error().format().find("outside runs x frames"), std::string::npos);
  EXPECT_FALSE(loadRun("/nonexistent/run.json").ok());
}

TEST(ImageDigest, OnePixelChangesIt) {
  FrameImage a;
  a.resize(16, 8);
  for (size_t i = 0; i < a.color.size(); ++i) a.color[i] = vec3(0.1f * float(i % 7), 0.5f, 0.25f);
  FrameImage b = a;
  EXPECT_EQ(imageDigest(a), imageDigest(b));
  b.at(5, 3).y = std::nextafter(b.at(5, 3).y, 1.0f);
  EXPECT_NE(imageDigest(a), imageDigest(b));
}

}  // namespace
}  // namespace nimbus
