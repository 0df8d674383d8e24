// Cloud sources and the cloud scene component: the procedural cumulus is
// deterministic and shaped as promised, OpenVDB files round-trip through
// the lattice resampling, bad input gives file-and-place messages, and the
// lighting is recomputed only when the sun or the cloud changes.
#include <gtest/gtest.h>
#include <cstring>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>

#include "nimbus/content/clouds.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/engine/components.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/clouds/module.h"
#include "nimbus/engine/log.h"
#include "nimbus/engine/parallel.h"
#include "test_support.h"

namespace nimbus {
namespace {

ProceduralCloudParams smallParams() {
  ProceduralCloudParams p;
  p.dims = {65, 17, 65};
  p.cellSize = 10.0f;
  p.seed = 4;
  p.coverage = 0.6f;
  return p;
}

TEST(ProceduralCloud, DeterministicOnAnyThreadCount) {
  std::shared_ptr<CloudField> one, two, again;
  {
    ParallelismLimit limit(1);
    one = *makeCumulusField(smallParams());
  }
  {
    ParallelismLimit limit(2);
    two = *makeCumulusField(smallParams());
    again = *makeCumulusField(smallParams());
  }
  EXPECT_EQ(one->density(), two->density());
  EXPECT_EQ(two->density(), again->density());
  ProceduralCloudParams other = smallParams();
  other.seed = 5;
  EXPECT_NE((*makeCumulusField(other))->density(), one->density());
}

TEST(ProceduralCloud, CumulusShape) {
  const std::shared_ptr<CloudField> f = *makeCumulusField(smallParams());
  const glm::ivec3 n = f->dims();
  EXPECT_GT(f->maxDensity(), 0.5f);
  EXPECT_LE(f->maxDensity(), 1.0f);
  // Empty at the lattice's sides, bottom and top: no walls.
  double sides = 0.0, filled = 0.0;
  for (int z = 0; z < n.z; ++z)
    for (int y = 0; y < n.y; ++y)
      for (int x = 0; x < n.x; ++x) {
        const float d = f->density()[f->index(x, y, z)];
        filled += d > 0.05f;
        if (x == 0 || z == 0 || x == n.x - 1 || z == n.z - 1 || y == 0 || y == n.y - 1) sides += d;
      }
  EXPECT_EQ(sides, 0.0);
  // Coverage: less cloud for smaller coverage, none for zero.
  ProceduralCloudParams less = smallParams();
  less.coverage = 0.35f;
  const std::shared_ptr<CloudField> g = *makeCumulusField(less);
  double filledLess = 0.0;
  for (float d : g->density()) filledLess += d > 0.05f;
  EXPECT_LT(filledLess, 0.8 * filled);
  EXPECT_GT(filledLess, 0.0);
  ProceduralCloudParams none = smallParams();
  none.coverage = 0.0f;
  EXPECT_FALSE(makeCumulusField(none).ok());
  // Flat bases: the lowest filled level is the same across most columns.
  int lowest[64] = {0};
  for (int z = 0; z < n.z; ++z)
    for (int x = 0; x < n.x; ++x)
      for (int y = 0; y < n.y; ++y)
        if (f->density()[f->index(x, y, z)] > 0.05f) {
          lowest[y]++;
          break;
        }
  int columns = 0, mode = 0;
  for (int y = 0; y < n.y; ++y) {
    columns += lowest[y];
    mode = std::max(mode, lowest[y]);
  }
  EXPECT_GT(columns, 200);
  EXPECT_GT(mode, columns / 4);
}

TEST(ProceduralCloud, BadLatticeIsAnError) {
  ProceduralCloudParams p = smallParams();
  p.dims = {64, 17, 65};
  auto r = makeCumulusField(p);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().format().find("2^L k + 1"), std::string::npos) << r.error().format();
}

// A linear density written as a VDB comes back on the lattice with the same
// values where the lattice samples inside the data.
TEST(VdbCloud, RoundTripThroughTheLattice) {
  const auto dir = test::outputDir("vdb_cloud");
  auto src = *CloudField::create({33, 17, 33}, 5.0f, "linear");
  for (int z = 0; z < 33; ++z)
    for (int y = 0; y < 17; ++y)
      for (int x = 0; x < 33; ++x) src->density()[src->index(x, y, z)] = 0.1f + 0.01f * float(x) + 0.02f * float(y) + 0.005f * float(z);
  src->updateRanges();
  ASSERT_TRUE(writeVdbCloud(*src, dir / "linear.vdb").ok());
  VdbImportParams p;
  p.cellSize = 5.0f;  // the voxel size: lattice points land on voxel centres
  auto r = importVdbCloud(dir / "linear.vdb", p);
  ASSERT_TRUE(r.ok()) << r.error().format();
  const CloudField& f = **r;
  // Active voxels [0, 32] x [0, 16] x [0, 32]: 33 x 17 x 33 cells of 5 m,
  // rounded up to multiples of the 16-cell roots the short axis holds.
  EXPECT_EQ(f.dims(), glm::ivec3(49, 33, 49));
  EXPECT_EQ(f.rootLevel(), 4);
  EXPECT_FLOAT_EQ(f.cellSize(), 5.0f);
  EXPECT_EQ((f.dims().x - 1) % (1 << f.rootLevel()), 0);
  // Compare at lattice points inside the data, through world coordinates.
  const vec3 srcCentre = 0.5f * vec3(32.0f, 16.0f, 32.0f);  // voxel-index centre of the data
  const vec3 dataCentre = srcCentre;                         // the import centres the active box
  double worst = 0.0;
  int compared = 0;
  for (int z = 0; z < f.dims().z; ++z)
    for (int y = 0; y < f.dims().y; ++y)
      for (int x = 0; x < f.dims().x; ++x) {
        const vec3 v = dataCentre + (vec3(float(x), float(y), float(z)) - 0.5f * vec3(f.dims() - 1));  // voxel coords
        if (glm::any(glm::lessThan(v, vec3(0.0f))) || glm::any(glm::greaterThan(v, vec3(32.0f, 16.0f, 32.0f)))) continue;
        const float expected = 0.1f + 0.01f * v.x + 0.02f * v.y + 0.005f * v.z;
        worst = std::max(worst, double(std::abs(f.density()[f.index(x, y, z)] - expected)));
        ++compared;
      }
  EXPECT_GT(compared, 5000);
  EXPECT_LT(worst, 1e-5);
  // maxCells sets the resolution of the longest axis.
  VdbImportParams coarse;
  coarse.maxCells = 16;
  auto c = importVdbCloud(dir / "linear.vdb", coarse);
  ASSERT_TRUE(c.ok()) << c.error().format();
  EXPECT_GE((*c)->dims().x - 1, 16);
  EXPECT_LE((*c)->dims().x - 1, 32);
}

TEST(VdbCloud, BadFilesGiveMessages) {
  const auto dir = test::outputDir("vdb_cloud_bad");
  auto missing = importVdbCloud(dir / "missing.vdb", {});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().format().find("missing.vdb: no such file"), std::string::npos) << missing.error().format();
  test::writeFile(dir / "text.vdb", "not a vdb file\n");
  auto text = importVdbCloud(dir / "text.vdb", {});
  ASSERT_FALSE(text.ok());
  EXPECT_NE(text.error().format().find("not an OpenVDB file"), std::string::npos) << text.error().format();
  // A file with a vector grid only.
  openvdb::initialize();
  openvdb::Vec3SGrid::Ptr v = openvdb::Vec3SGrid::create();
  v->setName("velocity");
  v->getAccessor().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 0, 0));
  openvdb::io::File out((dir / "vector.vdb").string());
  out.write({v});
  out.close();
  auto vec = importVdbCloud(dir / "vector.vdb", {});
  ASSERT_FALSE(vec.ok());
  EXPECT_NE(vec.error().format().find("no float grid in the file (grids: velocity)"), std::string::npos) << vec.error().format();
  VdbImportParams named;
  named.gridName = "density";
  auto wrong = importVdbCloud(dir / "vector.vdb", named);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.error().format().find("no float grid named 'density'"), std::string::npos) << wrong.error().format();
}

// Which grid: "density" before others whatever the order, else the first
// fog volume; the log says which. A level set is converted (inside dense),
// not rendered as a translucent box of distances.
TEST(VdbCloud, PrefersDensityAndConvertsLevelSets) {
  const auto dir = test::outputDir("vdb_cloud_choice");
  openvdb::initialize();
  auto box = [](const char* name, float value, openvdb::GridClass c) {
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName(name);
    g->setGridClass(c);
    g->setTransform(openvdb::math::Transform::createLinearTransform(10.0));
    g->fill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(15)), value, true);
    return g;
  };
  {
    openvdb::io::File out((dir / "heat_smoke.vdb").string());
    out.write({box("heat", 5.0f, openvdb::GRID_UNKNOWN), box("smoke", 1.0f, openvdb::GRID_FOG_VOLUME),
               box("density", 2.0f, openvdb::GRID_FOG_VOLUME)});
    out.close();
  }
  std::vector<std::string> log;
  const LogSink previous = setLogSink([&](LogLevel, const std::string& m) { log.push_back(m); });
  auto r = importVdbCloud(dir / "heat_smoke.vdb", {});
  setLogSink(previous);
  ASSERT_TRUE(r.ok()) << r.error().format();
  EXPECT_FLOAT_EQ((*r)->maxDensity(), 2.0f) << "the grid called density, not the alphabetically first";
  bool said = false;
  for (const std::string& m : log) said = said || m.find("using grid 'density'; also in the file: heat, smoke") != std::string::npos;
  EXPECT_TRUE(said) << "the log names the grid used and the others";
  {
    openvdb::io::File out((dir / "heat_smoke2.vdb").string());
    out.write({box("heat", 5.0f, openvdb::GRID_UNKNOWN), box("smoke", 1.0f, openvdb::GRID_FOG_VOLUME)});
    out.close();
  }
  auto fog = importVdbCloud(dir / "heat_smoke2.vdb", {});
  ASSERT_TRUE(fog.ok()) << fog.error().format();
  EXPECT_FLOAT_EQ((*fog)->maxDensity(), 1.0f) << "without density, the fog volume";
  // A level-set sphere of radius 100 m: density 1 inside, 0 outside.
  {
    openvdb::FloatGrid::Ptr ls = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(100.0f, openvdb::Vec3f(0.0f), 5.0f);
    ls->setName("surface");
    openvdb::io::File out((dir / "sphere_ls.vdb").string());
    out.write({ls});
    out.close();
  }
  VdbImportParams p;
  p.cellSize = 5.0f;
  auto sphere = importVdbCloud(dir / "sphere_ls.vdb", p);
  ASSERT_TRUE(sphere.ok()) << sphere.error().format();
  const CloudField& f = **sphere;
  size_t inside = 0, outside = 0, wrong = 0;
  for (int k = 0; k < f.dims().z; ++k)
    for (int j = 0; j < f.dims().y; ++j)
      for (int i = 0; i < f.dims().x; ++i) {
        const float r2 = glm::length(f.indexToCloud(vec3(float(i), float(j), float(k))));
        const float d = f.density()[f.index(i, j, k)];
        if (r2 < 95.0f) ++inside, wrong += d != 1.0f;
        if (r2 > 105.0f) ++outside, wrong += d != 0.0f;
      }
  EXPECT_GT(inside, 1000u);
  EXPECT_GT(outside, 1000u);
  EXPECT_EQ(wrong, 0u) << "inside the surface dense, outside empty, more than a voxel from it";
}

// Files fuzz_vdb found that made OpenVDB allocate gigabytes or loop for
// hours (a missing grid-offset flag, a 4 GB string, a vec3d stored in 12
// bytes, the delayed-load table's counts, 4 billion root tiles, a 2012
// file version whose header has a 16-byte UUID the check read as 36) or our own
// code overflow (an infinite extent): refused with a message, before
// OpenVDB reads what does not fit.
TEST(VdbCloud, CorruptLengthsAreRefusedBeforeOpenVdbAllocates) {
  const std::pair<const char*, const char*> cases[] = {
      {"oom-at-open.vdb", "without grid offsets"},      {"oom-metadata.vdb", "beyond the file's end"},
      {"oom-metadata-size.vdb", "beyond the file's end"}, {"oom-delayed-load.vdb", "beyond the file's end"},
      {"hang-tile-count.vdb", "a grid's tree is truncated"}, {"ubsan-extent.vdb", "beyond 1e9 m"},
      {"oom-old-version.vdb", "file version 214 is not supported (222 to 224 are"},
      {"oom-blosc-block.vdb", "a grid's tree is truncated"},
      {"tree-ends-before-blocks.vdb", "a grid's tree is truncated"},
      {"oom-delayed-load-overrun.vdb", "a grid's metadata is truncated"}};
  for (const auto& [name, fragment] : cases) {
    const auto file = test::sourceDir() / "fuzz" / "corpus" / "vdb" / name;
    auto r = importVdbCloud(file, {});
    ASSERT_FALSE(r.ok()) << name;
    EXPECT_NE(r.error().format().find(fragment), std::string::npos) << name << ": " << r.error().format();
  }
}

// The walk before OpenVDB reads a tree follows OpenVDB's layout for every
// way a float grid is stored (raw, zip, blosc, with and without mask
// compression, floats and halves; a grid whose inactive values are the
// background and a level set whose inactive values are +-background):
// each file loads, with the same densities. Positive control: a leaf
// block's size made huge, made the wrong raw size (OpenVDB would read that
// many bytes into a buffer of the size it expects) or a blosc header that
// disagrees with it are refused by the walk, before OpenVDB reads.
TEST(VdbCloud, TreeBlocksAreWalkedAsOpenVdbReadsThem) {
  const auto dir = test::outputDir("vdb_layouts");
  openvdb::initialize();
  auto fog = [] {
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");  // no grid class: OpenVDB never zips fog volumes or level sets
    g->setTransform(openvdb::math::Transform::createLinearTransform(5.0));
    auto a = g->getAccessor();
    for (int z = 0; z <= 20; ++z)
      for (int y = 0; y <= 20; ++y)
        for (int x = 0; x <= 20; ++x)
          if ((x - 10) * (x - 10) + (y - 10) * (y - 10) + (z - 10) * (z - 10) <= 100)
            a.setValue(openvdb::Coord(x, y, z), 0.25f + 0.03125f * float(x));  // exact in halves too
    return g;
  };
  using openvdb::io::COMPRESS_ACTIVE_MASK, openvdb::io::COMPRESS_BLOSC, openvdb::io::COMPRESS_NONE, openvdb::io::COMPRESS_ZIP;
  const uint32_t layouts[] = {COMPRESS_NONE,         COMPRESS_ZIP,          COMPRESS_BLOSC,
                              COMPRESS_ACTIVE_MASK, COMPRESS_ZIP | COMPRESS_ACTIVE_MASK, COMPRESS_BLOSC | COMPRESS_ACTIVE_MASK};
  float reference = -1.0f;  // the raw float layout's density, which every layout must give
  for (const uint32_t layout : layouts)
    for (const bool half : {false, true}) {
      const std::string name = "layout" + std::to_string(layout) + (half ? "h" : "f") + ".vdb";
      openvdb::FloatGrid::Ptr density = fog();
      openvdb::FloatGrid::Ptr surface = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(40.0f, openvdb::Vec3f(0.0f), 5.0f);
      surface->setName("surface");
      density->setSaveFloatAsHalf(half);
      surface->setSaveFloatAsHalf(half);
      openvdb::io::File out((dir / name).string());
      out.setCompression(layout);
      out.write({density, surface});
      out.close();
      VdbImportParams coarse;
      coarse.maxCells = 32;
      auto d = importVdbCloud(dir / name, coarse);
      ASSERT_TRUE(d.ok()) << name << ": " << d.error().format();
      if (reference < 0.0f) reference = (*d)->maxDensity();
      EXPECT_EQ((*d)->maxDensity(), reference) << name << ": the values are exact in halves too";
      EXPECT_GT(reference, 0.25f + 0.03125f * 15.0f);
      VdbImportParams ls = coarse;
      ls.gridName = "surface";
      auto s = importVdbCloud(dir / name, ls);
      ASSERT_TRUE(s.ok()) << name << ": " << s.error().format();
      EXPECT_FLOAT_EQ((*s)->maxDensity(), 1.0f) << name;
    }

  // The first leaf block of a one-grid file: its descriptor's block
  // position (after the header, empty file metadata, the grid count and the
  // name, type and parent strings), then the leaf's 64-byte mask and flag.
  auto write = [&](uint32_t layout) {
    const auto file = dir / ("one" + std::to_string(layout) + ".vdb");
    openvdb::io::File out(file.string());
    out.setCompression(layout);
    out.write({fog()});
    out.close();
    return file;
  };
  auto firstLeafBlock = [](const std::string& bytes) {
    size_t at = 8 + 4 + 8 + 1 + 36 + 4 + 4;
    for (int s = 0; s < 3; ++s) {
      uint32_t n = 0;
      std::memcpy(&n, bytes.data() + at, 4);
      at += 4 + n;
    }
    int64_t blockPos = 0;
    std::memcpy(&blockPos, bytes.data() + at + 8, 8);
    return size_t(blockPos) + 64 + 1;
  };
  auto refused = [&](const std::filesystem::path& file, const std::string& bytes, const char* what) {
    test::writeFile(file, bytes);
    auto r = importVdbCloud(file, {});
    ASSERT_FALSE(r.ok()) << what;
    EXPECT_NE(r.error().format().find("a grid's leaf data is truncated or holds a length beyond"), std::string::npos)
        << what << ": " << r.error().format();
  };
  for (const uint32_t layout : {COMPRESS_ZIP, COMPRESS_BLOSC}) {
    const auto file = write(layout);
    ASSERT_TRUE(importVdbCloud(file, {}).ok()) << "unchanged, it loads";
    const std::string bytes = test::readFile(file);
    const size_t block = firstLeafBlock(bytes);
    int64_t size = 0;
    std::memcpy(&size, bytes.data() + block, 8);
    ASSERT_GT(size, 16) << "a compressed first leaf";
    std::string huge = bytes;
    const int64_t terabyte = int64_t(1) << 40;
    std::memcpy(huge.data() + block, &terabyte, 8);
    refused(dir / "huge.vdb", huge, "a terabyte block");
    std::string raw = bytes;
    const int64_t wrongRaw = -int64_t(512 * 4 + 4);
    std::memcpy(raw.data() + block, &wrongRaw, 8);
    refused(dir / "raw.vdb", raw, "a raw block of the wrong size");
    if (layout == COMPRESS_BLOSC) {
      std::string header = bytes;
      const uint32_t more = uint32_t(size) + 64;
      std::memcpy(header.data() + block + 8 + 12, &more, 4);  // the blosc header's compressed bytes
      refused(dir / "blosc.vdb", header, "a blosc header that disagrees");
    }
  }
}

TEST(CloudScene, LoadsProceduralAndVdbClouds) {
  const auto dir = test::outputDir("cloud_scene");
  ASSERT_TRUE(writeVdbCloud(**makeCumulusField(smallParams()), dir / "cumulus.vdb").ok());
  test::writeFile(dir / "scene.json", R"({"entities": [
    {"name": "a", "transform": {"position": [0, 800, 0]},
     "cloud": {"source": {"procedural": {"dims": [65, 17, 65], "cellSize": 10, "seed": 4, "coverage": 0.6}},
               "lighting": "paper", "render": "ray", "accuracy": 50, "minimumAccuracy": 3, "morphing": false,
               "extinction": 0.05, "densityThreshold": 0.1, "zeroOpacityTest": false, "ambient": 0.2,
               "darkColor": [0.3, 0.3, 0.4], "brightColor": [1, 1, 1], "tableValues": 32, "tableLengths": 64}},
    {"name": "b", "cloud": {"source": {"vdb": "cumulus.vdb", "maxCells": 32}}}
  ]})");
  auto reg = loadScene(dir / "scene.json", fullSceneSchema());
  ASSERT_TRUE(reg.ok()) << reg.error().format();
  EXPECT_EQ(reg->count<Cloud>(), 2u);
  reg->view<Cloud, Name>().each([&](Entity, Cloud& c, Name& n) {
    if (n.value == "a") {
      EXPECT_EQ(c.field->dims(), glm::ivec3(65, 17, 65));
      EXPECT_EQ(c.lighting, CloudLighting::Paper);
      EXPECT_EQ(c.render, CloudRenderMode::RayCast);
      EXPECT_FLOAT_EQ(c.lod.accuracy, 50.0f);
      EXPECT_FLOAT_EQ(c.lod.minimumAccuracy, 3.0f);
      EXPECT_FALSE(c.lod.morphing);
      EXPECT_FALSE(c.zeroOpacityTest);
      EXPECT_EQ(c.tableValues, 32);
    } else {
      EXPECT_EQ(c.lighting, CloudLighting::SingleScattering);
      EXPECT_EQ(c.render, CloudRenderMode::Projected);
      EXPECT_LE(std::max({c.field->dims().x, c.field->dims().y, c.field->dims().z}) - 1, 64);
    }
  });
}

TEST(CloudScene, BadCloudsGiveMessages) {
  struct Case {
    const char* cloud;
    const char* fragment;
  };
  const Case cases[] = {
      {R"({})", "/entities/0/cloud: missing key 'source'"},
      {R"({"source": {}})", "/entities/0/cloud/source: give exactly one of 'procedural' and 'vdb'"},
      {R"({"source": {"procedural": {}, "vdb": "a.vdb"}})", "give exactly one of 'procedural' and 'vdb'"},
      {R"({"source": {"procedural": {"dims": [64, 17, 65]}}})", "/entities/0/cloud/source/procedural: "},
      {R"({"source": {"procedural": {"dims": [65, 17]}}})", "/entities/0/cloud/source/procedural/dims: "},
      {R"({"source": {"procedural": {"cellSize": -1}}})", "/entities/0/cloud/source/procedural/cellSize: "},
      {R"({"source": {"procedural": {"density": 1}}})", "/entities/0/cloud/source/procedural/density: unknown key"},
      {R"({"source": {"vdb": "missing.vdb"}})", "/entities/0/cloud/source/vdb: "},
      {R"({"source": {"procedural": {"dims": [33, 17, 33]}}, "render": "raster"})", "/entities/0/cloud/render: unknown value 'raster'"},
      {R"({"source": {"procedural": {"dims": [33, 17, 33]}}, "lighting": "pbr"})", "/entities/0/cloud/lighting: unknown value 'pbr'"},
      {R"({"source": {"procedural": {"dims": [33, 17, 33]}}, "minimumAccuracy": 0.5})", "/entities/0/cloud/minimumAccuracy: must be in"},
      {R"({"source": {"procedural": {"dims": [33, 17, 33]}}, "acuracy": 5})", "/entities/0/cloud/acuracy: unknown key 'acuracy'; did you mean 'accuracy'?"},
  };
  const auto dir = test::outputDir("cloud_scene_bad");
  for (const Case& c : cases) {
    const std::string text = std::string(R"({"entities": [{"cloud": )") + c.cloud + "}]}";
    auto r = parseScene(text, "scene.json", dir, fullSceneSchema());
    ASSERT_FALSE(r.ok()) << c.cloud;
    EXPECT_NE(r.error().format().find(c.fragment), std::string::npos)
        << "expected '" << c.fragment << "' in:\n" << r.error().format();
  }
}

// Lighting and the C-LOD errors are built on first use, kept while the sun
// and the cloud stay, rebuilt when either changes, and a scene without
// clouds builds nothing.
TEST(CloudScene, LightingIsRecomputedOnlyWhenTheSunOrTheCloudChanges) {
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{vec3(0, 0, 900), quat(1, 0, 0, 0), vec3(1)});
  r.emplace<Camera>(cam, Camera{45.0f, 1.0f, 5000.0f});
  const Entity sun = r.create();
  r.emplace<Sun>(sun, Sun{glm::normalize(vec3(0.3f, 0.8f, 0.2f)), vec3(1.0f), 3.0f, 0.53f});
  Engine engine(std::move(r));
  auto resources = registerCloudsSystems(engine);
  auto lightingBuilds = [&]() {
    Profiler profiler;
    profiler.beginFrame(0, 0.0);
    const FrameTime t{0, 0.0, 0.0};
    engine.update(t, profiler);
    engine.prepareView(t, 32, 32, profiler);
    FrameDescription frame = engine.extract(t, 32, 32, profiler);
    FrameImage image;
    Renderer renderer;
    EXPECT_TRUE(renderer.render(frame, image, profiler).ok());
    profiler.endFrame();
    int n = 0;
    for (const std::string& b : profiler.lastFrame()->builds) n += b.find("cloud lighting") != std::string::npos;
    return n;
  };
  EXPECT_EQ(lightingBuilds(), 0);
  EXPECT_EQ(resources->entryCount(), 0u);
  const Entity e = engine.registry().create();
  engine.registry().emplace<Transform>(e);
  Cloud cloud;
  cloud.field = *makeCumulusField(smallParams());
  engine.registry().emplace<Cloud>(e, cloud);
  EXPECT_EQ(lightingBuilds(), 1);
  EXPECT_EQ(lightingBuilds(), 0);
  engine.registry().get<Sun>(sun).direction = glm::normalize(vec3(-0.3f, 0.7f, 0.2f));
  EXPECT_EQ(lightingBuilds(), 1);
  EXPECT_EQ(lightingBuilds(), 0);
  engine.registry().get<Cloud>(e).lighting = CloudLighting::Paper;
  EXPECT_EQ(lightingBuilds(), 1);
  engine.registry().get<Cloud>(e).field->density()[100] += 0.5f;
  engine.registry().get<Cloud>(e).field->updateRanges();
  EXPECT_EQ(lightingBuilds(), 1);
  // Turning the cloud's entity turns the sun in its space: relit.
  engine.registry().get<Transform>(e).rotation = glm::angleAxis(0.5f, vec3(0, 1, 0));
  EXPECT_EQ(lightingBuilds(), 1);
  EXPECT_EQ(lightingBuilds(), 0);
  engine.registry().destroy(e);
  lightingBuilds();
  lightingBuilds();
  EXPECT_EQ(resources->entryCount(), 0u);
}

// A frame depends only on the scene and its time (issue 18): a sun turned
// by a hundredth of a degree relights the cloud, so the frame after it is
// the frame rendered alone, bit for bit. (The lighting used to be kept
// while the sun turned by less than about 0.26 degrees: the frame then
// showed the light of frames before it.)
TEST(CloudScene, AFrameAfterASlightlyDifferentSunIsTheFrameRenderedAlone) {
  const vec3 first = glm::normalize(vec3(0.3f, 0.8f, 0.2f));
  const vec3 turned = glm::angleAxis(glm::radians(0.01f), vec3(0, 1, 0)) * first;
  ASSERT_NE(first, turned);
  auto makeEngine = [](const vec3& sunDirection) {
    Registry r;
    const Entity cam = r.create();
    r.emplace<Transform>(cam, Transform{vec3(0, 0, 900), quat(1, 0, 0, 0), vec3(1)});
    r.emplace<Camera>(cam, Camera{45.0f, 1.0f, 5000.0f});
    r.emplace<Sun>(r.create(), Sun{sunDirection, vec3(1.0f), 3.0f, 0.53f});
    const Entity e = r.create();
    r.emplace<Transform>(e);
    Cloud cloud;
    cloud.field = *makeCumulusField(smallParams());
    r.emplace<Cloud>(e, cloud);
    auto engine = std::make_unique<Engine>(std::move(r));
    registerCloudsSystems(*engine);
    return engine;
  };
  auto render = [](Engine& engine, int& lightingBuilds) {
    Profiler profiler;
    const FrameImage image = test::renderFrame(engine, 48, 48, 0.0, {}, &profiler);
    lightingBuilds = 0;
    for (const std::string& b : profiler.lastFrame()->builds) lightingBuilds += b.find("cloud lighting") != std::string::npos;
    return image;
  };
  int builds = 0;
  auto played = makeEngine(first);
  const FrameImage before = render(*played, builds);
  played->registry().get<Sun>(played->registry().view<Sun>().front()).direction = turned;
  const FrameImage after = render(*played, builds);
  EXPECT_EQ(builds, 1) << "the turned sun relights the cloud";
  auto alone = makeEngine(turned);
  const FrameImage reference = render(*alone, builds);
  EXPECT_EQ(imageDigest(after), imageDigest(reference));
  // Positive control: the turn shows in the picture, so keeping the old light would be seen.
  EXPECT_NE(imageDigest(before), imageDigest(reference));
}

}  // namespace
}  // namespace nimbus
