// Rendered images of the analytic media scenes against closed-form answers:
// a box in front of a mesh, a mesh inside a box, two overlapping boxes and a
// camera inside a box. The expected value of every pixel is integrated here
// independently, piece by piece along the pixel's ray, in double precision.
#include <gtest/gtest.h>

#include <algorithm>

#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "test_support.h"

namespace nimbus {
namespace {

struct Interval {
  double t0, t1;
};

bool slab(const dvec3& o, const dvec3& d, const BoxSpec& b, Interval& out) {
  double t0 = -1e300, t1 = 1e300;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) {
      if (o[a] < b.min[a] || o[a] > b.max[a]) return false;
      continue;
    }
    double ta = (double(b.min[a]) - o[a]) / d[a], tb = (double(b.max[a]) - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  out = {t0, t1};
  return t1 > t0;
}

// Expected radiance along one ray: integrate the piecewise-constant medium
// between the near plane and the wall, then add the attenuated wall.
dvec3 expected(const MediaTestScene& s, const Ray& ray, double tNear) {
  const dvec3 o(ray.origin), d(ray.direction);
  const double tWall = (double(s.wallZ) - o.z) / d.z;
  std::vector<double> cuts = {tNear, tWall};
  std::vector<Interval> in(s.boxes.size(), Interval{0, -1});
  for (size_t i = 0; i < s.boxes.size(); ++i) {
    if (!slab(o, d, s.boxes[i], in[i])) continue;
    cuts.push_back(std::clamp(in[i].t0, tNear, tWall));
    cuts.push_back(std::clamp(in[i].t1, tNear, tWall));
  }
  std::sort(cuts.begin(), cuts.end());
  dvec3 radiance(0.0);
  double transmittance = 1.0;
  for (size_t k = 0; k + 1 < cuts.size(); ++k) {
    const double a = cuts[k], b = cuts[k + 1], mid = 0.5 * (a + b);
    if (b <= a) continue;
    double sigma = 0.0;
    dvec3 q(0.0);
    for (size_t i = 0; i < s.boxes.size(); ++i) {
      if (mid > in[i].t0 && mid < in[i].t1) {
        sigma += s.boxes[i].sigmaT;
        q += dvec3(s.boxes[i].emission);
      }
    }
    const double len = b - a;
    const double T = std::exp(-sigma * len);
    radiance += transmittance * q * (sigma > 0 ? (1 - T) / sigma : len);
    transmittance *= T;
  }
  return radiance + transmittance * dvec3(s.wallRadiance);
}

class MediaRender : public ::testing::TestWithParam<MediaTestCase> {};

TEST_P(MediaRender, MatchesAnalyticAnswer) {
  MediaTestScene s = makeMediaTestScene(GetParam());
  Engine engine(std::move(s.registry));
  constexpr int W = 64, H = 48;
  for (RayMode mode : {RayMode::Packet, RayMode::Single}) {
    RenderSettings settings;
    settings.rayMode = mode;
    const FrameImage image = test::renderFrame(engine, W, H, 0.0, settings);
    CameraView view;
    view.width = W;
    view.height = H;
    view.verticalFovRadians = glm::radians(s.fovDegrees);
    view.nearPlane = s.nearPlane;
    double worst = 0.0;
    int inMedium = 0;
    for (int y = 0; y < H; ++y) {
      for (int x = 0; x < W; ++x) {
        const Ray ray = view.ray(float(x) + 0.5f, float(y) + 0.5f);
        const dvec3 e = expected(s, ray, double(view.nearT(ray.direction)));
        const vec3 got = image.at(x, y);
        for (int c = 0; c < 3; ++c) {
          const double err = std::abs(double(got[c]) - e[c]);
          worst = std::max(worst, err);
          // Float ray-box distances and float Embree hits: 1e-4 relative.
          ASSERT_NEAR(got[c], e[c], 1e-5 + 1e-4 * std::abs(e[c]))
              << mediaTestCaseName(GetParam()) << " pixel " << x << "," << y << " channel " << c;
        }
        if (glm::length(dvec3(got) - dvec3(s.wallRadiance)) > 1e-3) ++inMedium;
        // Depth is the distance along the ray to the wall.
        const double tWall = (double(s.wallZ)) / double(ray.direction.z);
        ASSERT_NEAR(image.depth[size_t(y * W + x)], tWall, 1e-4 * tWall);
      }
    }
    // The media must actually cover part of the image for this to mean anything.
    EXPECT_GT(inMedium, W * H / 20) << mediaTestCaseName(GetParam());
    RecordProperty(mediaTestCaseName(GetParam()) + (mode == RayMode::Packet ? "_packet" : "_single") + "_max_error",
                   std::to_string(worst));
  }
}

INSTANTIATE_TEST_SUITE_P(AnalyticScenes, MediaRender, ::testing::ValuesIn(allMediaTestCases()),
                         [](const auto& param) {
                           std::string n = mediaTestCaseName(param.param);
                           std::replace(n.begin(), n.end(), '-', '_');
                           return n;
                         });

TEST(MediaRender, MediumBehindTheWallIsHidden) {
  MediaTestScene s = makeMediaTestScene(MediaTestCase::BoxInFrontOfMesh);
  // Move the box behind the wall.
  s.registry.view<HomogeneousMedium, Transform>().each(
      [](Entity, HomogeneousMedium&, Transform& t) { t.position.z = -20.0f; });
  Engine engine(std::move(s.registry));
  const FrameImage image = test::renderFrame(engine, 32, 24, 0.0);
  for (const vec3& c : image.color) {
    EXPECT_NEAR(c.r, s.wallRadiance.r, 1e-5f);
    EXPECT_NEAR(c.b, s.wallRadiance.b, 1e-5f);
  }
}

}  // namespace
}  // namespace nimbus
