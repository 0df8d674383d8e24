// Visibility-preprocessed isosurfaces (paper 000, Sec. 4.3): the extracted
// voxels render exactly the first-hit image of the whole segmented volume
// for views inside their region, 24 regions extract fewer voxels than 6, and
// cutting planes match the brute-force reference.
#include <gtest/gtest.h>

#include <random>

#include "nimbus/content/phantoms.h"
#include "nimbus/volumes/visible_iso.h"

namespace nimbus {
namespace {

OrthoView viewAlong(const vec3& d, int size, float extent) {
  OrthoView v;
  v.direction = glm::normalize(d);
  v.up = std::abs(v.direction.y) > 0.9f ? vec3(0, 0, 1) : vec3(0, 1, 0);
  v.width = v.height = size;
  v.pixelSize = 1.5f * extent / float(size);
  return v;
}

TEST(VisibleIso, ExtractedVoxelsRenderTheFirstHitImageExactly) {
  auto grid = makeSheppLogan(48);
  const float threshold = 0.3f * grid->maxValue();
  std::mt19937 rng(4);
  std::normal_distribution<float> n(0.0f, 1.0f);
  for (bool twentyFour : {false, true}) {
    VisibleIsoSurface iso(grid, threshold, twentyFour);
    for (int i = 0; i < 12; ++i) {
      const vec3 d(n(rng), n(rng), n(rng));
      const OrthoView v = viewAlong(d, 80, grid->extent().x);
      const ShearWarpImage fast = iso.render(v, {}, 0.0f, false);
      const ShearWarpImage all = iso.render(v, {}, 0.0f, true);
      ASSERT_EQ(fast.color, all.color) << "direction " << d.x << "," << d.y << "," << d.z << " 24 " << twentyFour;
      ASSERT_EQ(fast.alpha, all.alpha);
    }
  }
}

TEST(VisibleIso, TwentyFourRegionsExtractFewerVoxels) {
  auto grid = makeSheppLogan(64);
  const float threshold = 0.3f * grid->maxValue();
  VisibleIsoSurface six(grid, threshold, false), many(grid, threshold, true);
  for (const ViewRegion& r : many.regions()) {
    const size_t n24 = many.extractedCount(r);
    const size_t n6 = six.extractedCount(ViewRegion{r.axis, r.positive, 0, 0});
    EXPECT_LE(n24, n6);
    EXPECT_GT(n24, 0u);
  }
  const double rate6 = double(six.extractedCount(six.regions()[0])) / double(six.segmentedCount());
  const double rate24 = double(many.extractedCount(many.regions()[0])) / double(many.segmentedCount());
  RecordProperty("extracted_fraction_6", std::to_string(rate6));
  RecordProperty("extracted_fraction_24", std::to_string(rate24));
  EXPECT_LT(rate6, 0.5) << "most segmented voxels are hidden from any one region";
}

TEST(VisibleIso, CuttingPlanesMatchTheReference) {
  auto grid = makeSpherePhantom(48, 0.7f);
  VisibleIsoSurface iso(grid, 0.0f, true);  // the sphere surface
  for (const CuttingPlane& plane : {CuttingPlane{vec3(0, 0, 1), 0.0f}, CuttingPlane{vec3(0.3f, 0.2f, 1.0f), 0.01f},
                                    CuttingPlane{vec3(1, 0, 0), -0.02f}}) {
    const OrthoView v = viewAlong(vec3(0.2f, -0.3f, -1.0f), 72, grid->extent().x);
    // Region of interest below the iso value: the cut shows the inside of the sphere.
    const ShearWarpImage fast = iso.render(v, {plane}, -0.1f, false);
    const ShearWarpImage all = iso.render(v, {plane}, -0.1f, true);
    size_t differ = 0;
    for (size_t i = 0; i < fast.color.size(); ++i) differ += fast.color[i] != all.color[i];
    EXPECT_EQ(differ, 0u) << "plane " << plane.normal.x << "," << plane.normal.y << "," << plane.normal.z;
    const ShearWarpImage uncut = iso.render(v, {}, -0.1f, false);
    EXPECT_NE(fast.color, uncut.color) << "the plane must change the picture";
  }
}

}  // namespace
}  // namespace nimbus
