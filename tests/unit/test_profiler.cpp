#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "nimbus/engine/profiler.h"

namespace nimbus {
namespace {

TEST(Profiler, QuantilesAndSummary) {
  EXPECT_EQ(quantile({}, 0.5), 0.0);
  EXPECT_EQ(quantile({3, 1, 2}, 0.5), 2.0);
  EXPECT_DOUBLE_EQ(quantile({0, 10}, 0.95), 9.5);
  Profiler p;
  for (int i = 0; i < 20; ++i) {
    p.beginFrame(uint64_t(i), i * 0.1);
    p.record("a", double(i));
    if (i % 2) p.recordNotRun("b");
    else p.record("b", 1.0);
    p.counter("rays", 10);
    p.counter("rays", 5);
    p.endFrame();
  }
  const auto s = p.summarize();
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].name, "a");
  EXPECT_DOUBLE_EQ(s[0].median, 9.5);
  EXPECT_DOUBLE_EQ(s[0].p95, 18.05);
  EXPECT_EQ(s[1].framesRun, 10u);
  EXPECT_EQ(s[1].framesNotRun, 10u);
  EXPECT_EQ(p.lastFrame()->counter("rays"), 15.0);

  const auto j = nlohmann::json::parse(p.toJson());
  EXPECT_EQ(j["frames"].size(), 20u);
  EXPECT_EQ(j["frames"][1]["notRun"][0], "b");
  EXPECT_EQ(j["summary"][0]["medianMs"], 9.5);
  const std::string csv = p.toCsv();
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "frame,time,a,b");
  EXPECT_NE(csv.find("\n1,0.100000,1.0000,\n"), std::string::npos) << csv.substr(0, 200);
}

TEST(Profiler, WorkOutsideFramesIsKeptApart) {
  Profiler p;
  p.built("table (first use)");
  p.beginFrame(0, 0.0);
  p.record("x", 1.0);
  p.endFrame();
  EXPECT_EQ(p.summarize().size(), 1u);
  EXPECT_EQ(p.frames().front().builds.size(), 1u);
}

}  // namespace
}  // namespace nimbus
