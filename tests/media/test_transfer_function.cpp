#include <gtest/gtest.h>

#include <random>

#include <nlohmann/json.hpp>

#include "nimbus/media/transfer_function.h"
#include "test_support.h"

namespace nimbus {
namespace {

TransferFunction ramp() {
  return TransferFunction::create({{0.0, {0, 0, 0}}, {1.0, {1, 0.5f, 0.25f}}}, {{0.0, 0.0}, {1.0, 0.5}}).value();
}

TEST(TransferFunction, EvaluatesPiecewiseLinearInTau) {
  const TransferFunction tf = ramp();
  const double tauEnd = -std::log(0.5);
  EXPECT_NEAR(tf.extinction(0.5), 0.5 * tauEnd, 1e-15);
  EXPECT_NEAR(tf.alpha(1.0), 0.5, 1e-15);
  EXPECT_NEAR(tf.extinction(-3.0), 0.0, 0.0);  // ends hold
  EXPECT_NEAR(tf.extinction(7.0), tauEnd, 1e-15);
  EXPECT_NEAR(tf.color(0.5).g, 0.25f, 1e-7f);
  EXPECT_EQ(tf.maxColor(), vec3(1, 0.5f, 0.25f));
}

TEST(TransferFunction, IntegralsAreExact) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<ColorPoint> c;
  std::vector<OpacityPoint> o;
  for (int i = 0; i < 12; ++i) c.push_back({u(rng), vec3(float(u(rng)), float(u(rng)), float(u(rng)))});
  for (int i = 0; i < 15; ++i) o.push_back({u(rng), u(rng)});
  o.push_back({0.5, 0.9});  // a step: two points at one value
  o.push_back({0.5, 0.1});
  const TransferFunction tf = TransferFunction::create(c, o).value();
  for (auto [a, b] : {std::pair{0.0, 1.0}, {0.13, 0.77}, {0.49, 0.51}, {-0.5, 1.5}}) {
    // Midpoint quadrature with 2e6 steps: error about 1e-10 here.
    const int steps = 2000000;
    double tau = 0.0;
    dvec3 e(0.0);
    const double h = (b - a) / steps;
    for (int k = 0; k < steps; ++k) {
      const double s = a + (k + 0.5) * h;
      tau += tf.extinction(s) * h;
      e += tf.extinction(s) * dvec3(tf.color(s)) * h;
    }
    EXPECT_NEAR(tf.integrateExtinction(a, b), tau, 1e-7) << a << " " << b;
    const dvec3 got = tf.integrateEmission(a, b);
    EXPECT_NEAR(got.x, e.x, 1e-7);
    EXPECT_NEAR(got.z, e.z, 1e-7);
  }
  EXPECT_EQ(tf.integrateExtinction(0.3, 0.3), 0.0);
}

TEST(TransferFunction, InvalidPointsAreErrors) {
  EXPECT_FALSE(TransferFunction::create({}, {{0, 0}}).ok());
  EXPECT_FALSE(TransferFunction::create({{0, {1, 1, 1}}}, {{0, 1.5}}).ok());
  EXPECT_FALSE(TransferFunction::create({{0, {-1, 1, 1}}}, {{0, 0.5}}).ok());
  EXPECT_FALSE(TransferFunction::create({{NAN, {1, 1, 1}}}, {{0, 0.5}}).ok());
  // alpha = 1 is allowed and finite.
  auto opaque = TransferFunction::create({{0, {1, 1, 1}}}, {{0, 1.0}});
  ASSERT_TRUE(opaque.ok());
  EXPECT_TRUE(std::isfinite(opaque->extinction(0.0)));
  EXPECT_GE(opaque->alpha(0.0), 0.9999989);
}

TEST(TransferFunction, PresetsAndJson) {
  for (const std::string& name : transferFunctionPresetNames()) {
    auto tf = transferFunctionPreset(name);
    ASSERT_TRUE(tf.ok()) << name;
    auto back = JsonDocument::parse(transferFunctionToJson(*tf), "tf.json");
    ASSERT_TRUE(back.ok());
    JsonDiagnostics d("tf.json");
    JsonObjectReader r((*back)->root(), "", d);
    (void)r.string("format");
    auto again = readTransferFunction(r);
    ASSERT_TRUE(again.has_value()) << d.errors().format();
    EXPECT_EQ(again->hash(), tf->hash()) << name;
  }
  EXPECT_FALSE(transferFunctionPreset("nope").ok());
  // A preset mapped onto a data range.
  const auto j = nlohmann::json::parse(R"({"preset": "grey-ramp", "range": [100, 300]})");
  JsonDiagnostics d("s.json");
  JsonObjectReader r(j, "/tf", d);
  auto tf = readTransferFunction(r);
  ASSERT_TRUE(tf);
  EXPECT_NEAR(tf->color(200.0).r, 0.5f, 1e-6f);
}

TEST(TransferFunction, JsonErrors) {
  struct Case {
    const char* text;
    const char* fragment;
  };
  const Case cases[] = {
      {R"({"colors": [[0, 1, 1]], "opacities": [[0, 0.5]]})", "/tf/colors/0: expected [value, r, g, b]"},
      {R"({"colors": [[0, 1, 1, 1]], "opacities": [[0, 1.5]]})", "/tf/opacities/0/1: opacity must be in [0, 1]"},
      {R"({"colors": [[0, 1, 1, 1]]})", "/tf: missing key 'opacities'"},
      {R"({"preset": "bone"})", "/tf/preset: unknown value 'bone'"},
      {R"({"preset": "ct-bone", "range": [5, 1]})", "/tf/range: must be [low, high]"},
      {R"({"colors": [[0, 1, 1, 1]], "opacities": [[0, 0.5]], "gamma": 2})", "/tf/gamma: unknown key 'gamma'"},
  };
  for (const Case& c : cases) {
    const auto j = nlohmann::json::parse(c.text);
    JsonDiagnostics d("s.json");
    JsonObjectReader r(j, "/tf", d);
    EXPECT_FALSE(readTransferFunction(r).has_value()) << c.text;
    EXPECT_NE(d.errors().format().find(c.fragment), std::string::npos) << d.errors().format();
  }
}

}  // namespace
}  // namespace nimbus
