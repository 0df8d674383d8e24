// Height-field sources: 16-bit PNG round trip, float TIFF, SRTM .hgt with
// voids, resampling of other sizes, bad files, and the scene keys.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <optional>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/terrain_sources.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/terrain/module.h"
#include "nimbus/terrain/terrain.h"
#include "test_support.h"

namespace nimbus {
namespace {

TEST(HeightFiles, Png16RoundTrip) {
  ProceduralTerrainParams p;
  p.size = 129;
  p.height = 800.0f;
  auto f = *makeProceduralTerrain(p);
  const auto dir = test::outputDir("height_png");
  ASSERT_TRUE(writeHeightFieldPng(*f, dir / "h.png", 0.0f, 1000.0f).ok());
  HeightFileParams hp;
  hp.spacing = vec2(10.0f);
  hp.heightScale = 1000.0f / 65535.0f;
  auto g = loadHeightField(dir / "h.png", hp);
  ASSERT_TRUE(g.ok()) << g.error().format();
  ASSERT_EQ((*g)->size(), 129);
  for (size_t i = 0; i < f->heights().size(); ++i) ASSERT_NEAR((*g)->heights()[i], f->heights()[i], 0.01f);
}

TEST(HeightFiles, FloatTiffIsResampledToTwoToTheNPlusOne) {
  const auto dir = test::outputDir("height_tif");
  const int w = 100, h = 100;
  std::vector<float> px(size_t(w) * h);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) px[size_t(j) * w + i] = 2.0f * float(i) + 3.0f * float(j);  // a plane
  auto out = OIIO::ImageOutput::create((dir / "h.tif").string());
  ASSERT_TRUE(out);
  ASSERT_TRUE(out->open((dir / "h.tif").string(), OIIO::ImageSpec(w, h, 1, OIIO::TypeDesc::FLOAT)));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
  HeightFileParams hp;
  hp.spacing = vec2(30.0f);
  auto g = loadHeightField(dir / "h.tif", hp);
  ASSERT_TRUE(g.ok()) << g.error().format();
  EXPECT_EQ((*g)->size(), 129);
  EXPECT_NEAR((*g)->extent().x, 99.0f * 30.0f, 1e-2f);  // the extent is kept
  EXPECT_NEAR((*g)->extent().y, 99.0f * 30.0f, 1e-2f);
  EXPECT_EQ((*g)->sourceSize(), glm::ivec2(100, 100));
  // A plane stays a plane under bilinear resampling: corners and middle.
  EXPECT_NEAR((*g)->at(0, 0), 0.0f, 1e-3f);
  EXPECT_NEAR((*g)->at(128, 128), 2.0f * 99.0f + 3.0f * 99.0f, 1e-2f);
  EXPECT_NEAR((*g)->at(64, 64), 0.5f * 5.0f * 99.0f, 1e-2f);
}

TEST(HeightFiles, SrtmTileWithVoids) {
  const auto dir = test::outputDir("height_hgt");
  const int n = 1201;
  std::vector<uint8_t> raw(size_t(n) * n * 2);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      int16_t v = int16_t(100 + i / 10);
      if (i == 600 && j == 600) v = -32768;  // a void
      const size_t k = (size_t(j) * n + i) * 2;
      raw[k] = uint8_t(uint16_t(v) >> 8);
      raw[k + 1] = uint8_t(uint16_t(v) & 0xff);
    }
  std::ofstream(dir / "N47E008.hgt", std::ios::binary).write(reinterpret_cast<const char*>(raw.data()), std::streamsize(raw.size()));
  auto g = loadHeightField(dir / "N47E008.hgt", HeightFileParams{});
  ASSERT_TRUE(g.ok()) << g.error().format();
  EXPECT_EQ((*g)->size(), 2049);
  // 3 arc-seconds: 92.66 m north-south; east-west times cos(47.5 degrees).
  const float northSouth = 3.0f * 111195.0f / 3600.0f;
  EXPECT_NEAR((*g)->spacing().y, northSouth * 1200.0f / 2048.0f, 1e-3f);
  EXPECT_NEAR((*g)->spacing().x, northSouth * std::cos(47.5f * 3.14159265f / 180.0f) * 1200.0f / 2048.0f, 1e-3f);
  EXPECT_NEAR((*g)->extent().x / (*g)->extent().y, 0.6756f, 1e-3f) << "a tile at 47 N is two thirds as wide as it is tall";
  EXPECT_GT((*g)->minHeight(), 99.0f) << "the void was filled";
  EXPECT_LT((*g)->maxHeight(), 221.0f);
}

// SRTM voids are filled by Laplace's equation, which keeps a plane a plane,
// in linear time. A 20x40 void in a tilted plane is filled close to the
// plane (the earlier onion-peel fill made a flat mesa with a crease there),
// and a tile with a single valid sample (quadratic before: it hung) comes
// out flat at that sample's height.
TEST(HeightFiles, SrtmVoidsAreFilledSmoothlyInLinearTime) {
  const auto dir = test::outputDir("height_hgt_voids");
  const int n = 1201;
  auto write = [&](const std::string& name, auto height) {
    std::vector<uint8_t> raw(size_t(n) * n * 2);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const int16_t v = int16_t(height(i, j));
        const size_t k = (size_t(j) * n + i) * 2;
        raw[k] = uint8_t(uint16_t(v) >> 8);
        raw[k + 1] = uint8_t(uint16_t(v) & 0xff);
      }
    std::ofstream(dir / name, std::ios::binary).write(reinterpret_cast<const char*>(raw.data()), std::streamsize(raw.size()));
    return dir / name;
  };
  // The plane h = i + 2 j (metres), with a void of 40 x 20 samples.
  const auto plane = write("N10E010.hgt", [](int i, int j) {
    return i >= 500 && i < 540 && j >= 600 && j < 620 ? -32768 : i + 2 * j;
  });
  auto g = loadHeightField(plane, HeightFileParams{});
  ASSERT_TRUE(g.ok()) << g.error().format();
  // Resampled bilinearly to 2049: still the plane, in the file's samples.
  const float scale = 1200.0f / 2048.0f;
  float worst = 0.0f, worstInVoid = 0.0f;
  for (int j = 0; j < (*g)->size(); ++j)
    for (int i = 0; i < (*g)->size(); ++i) {
      const float x = float(i) * scale, y = float(j) * scale;
      const float error = std::abs((*g)->at(i, j) - (x + 2.0f * y));
      worst = std::max(worst, error);
      if (x > 500 && x < 539 && y > 600 && y < 619) worstInVoid = std::max(worstInVoid, error);
    }
  std::printf("plane with a 40x20 void: largest error %.3f m (in the void %.3f m)\n", worst, worstInVoid);
  EXPECT_LT(worst, 1.5f) << "measured 1.04 m";
  EXPECT_EQ(worst, worstInVoid) << "outside the void the plane is exact";
  // One valid sample, 1,442,400 voids.
  const auto single = write("N11E010.hgt", [](int i, int j) { return i == 7 && j == 900 ? 321 : -32768; });
  auto flat = loadHeightField(single, HeightFileParams{});
  ASSERT_TRUE(flat.ok()) << flat.error().format();
  EXPECT_EQ((*flat)->minHeight(), 321.0f);
  EXPECT_EQ((*flat)->maxHeight(), 321.0f);
}

// A non-square raster keeps its extent on each axis: a 257x129 cone of
// radius 500 m at 10 m spacing stays round (it rendered as a 500x1000 m
// ellipse when both axes took one spacing after resampling to 257^2).
TEST(HeightFiles, NonSquareRasterKeepsItsExtentPerAxis) {
  const auto dir = test::outputDir("height_nonsquare");
  const int w = 257, h = 129;
  const float spacing = 10.0f, radius = 500.0f;
  std::vector<float> px(size_t(w) * h);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const float x = (float(i) - 128.0f) * spacing, z = (float(j) - 64.0f) * spacing;
      px[size_t(j) * w + i] = std::max(0.0f, radius - std::sqrt(x * x + z * z));  // 1 m up per metre in
    }
  auto out = OIIO::ImageOutput::create((dir / "cone.tif").string());
  ASSERT_TRUE(out->open((dir / "cone.tif").string(), OIIO::ImageSpec(w, h, 1, OIIO::TypeDesc::FLOAT)));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
  HeightFileParams hp;
  hp.spacing = vec2(spacing);
  auto g = loadHeightField(dir / "cone.tif", hp);
  ASSERT_TRUE(g.ok()) << g.error().format();
  const HeightField& f = **g;
  EXPECT_EQ(f.size(), 257);
  EXPECT_EQ(f.sourceSize(), glm::ivec2(w, h));
  EXPECT_EQ(f.extent(), vec2(2560.0f, 1280.0f));
  EXPECT_EQ(f.spacing(), vec2(10.0f, 5.0f));
  // Placed at the origin, the cone is as wide along z as along x.
  const vec3 centre(0.0f);
  for (const vec2 dir2 : {vec2(1, 0), vec2(-1, 0), vec2(0, 1), vec2(0, -1), glm::normalize(vec2(1, 1))}) {
    for (const float r : {0.0f, 250.0f, 480.0f}) {
      const std::optional<float> y = terrainSurfaceHeight(f, centre, r * dir2.x, r * dir2.y);
      ASSERT_TRUE(y.has_value());
      EXPECT_NEAR(*y, radius - r, 3.0f) << "at " << r << " m along (" << dir2.x << ", " << dir2.y << ")";
    }
    const std::optional<float> outside = terrainSurfaceHeight(f, centre, 560.0f * dir2.x, 560.0f * dir2.y);
    ASSERT_TRUE(outside.has_value());
    EXPECT_EQ(*outside, 0.0f);
  }
  // Positive control: with one spacing for both axes (the old behaviour)
  // the cone would reach 1000 m along z, where this field is flat.
  EXPECT_EQ(terrainSurfaceHeight(f, centre, 0.0f, 640.0f).value_or(-1.0f), 0.0f);
}

TEST(HeightFiles, SceneSpacingPerAxis) {
  const auto dir = test::outputDir("height_scene_axes");
  std::vector<float> px(size_t(33) * 33, 1.0f);
  auto out = OIIO::ImageOutput::create((dir / "flat.tif").string());
  ASSERT_TRUE(out->open((dir / "flat.tif").string(), OIIO::ImageSpec(33, 33, 1, OIIO::TypeDesc::FLOAT)));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
  out->close();
  auto scene = parseScene(R"({"entities": [{"terrain": {"source": {"file": "flat.tif", "spacing": [10, 20]}}}]})", "scene.json",
                          dir, fullSceneSchema());
  ASSERT_TRUE(scene.ok()) << scene.error().format();
  scene->view<Terrain>().each([&](Entity, const Terrain& t) { EXPECT_EQ(t.field->extent(), vec2(320.0f, 640.0f)); });
  auto bad = parseScene(R"({"entities": [{"terrain": {"source": {"file": "flat.tif", "spacing": [10, -1]}}}]})", "scene.json",
                        dir, fullSceneSchema());
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().format().find("[x, z]"), std::string::npos) << bad.error().format();
}

// DEMs through GDAL: a GeoTIFF's geotransform gives the spacing in its CRS's
// units (UTM metres, US survey feet, degrees at the raster's latitude), its
// nodata value marks voids that are filled, and the band's unit converts
// the heights; an ESRI ASCII grid reads the same way.
std::filesystem::path writeGeoTiff(const std::filesystem::path& file, int w, int h, const double gt[6], const char* srs,
                                   const std::function<float(int, int)>& value, std::optional<double> noData = {},
                                   const char* heightUnit = nullptr) {
  GDALAllRegister();
  GDALDriverH driver = GDALGetDriverByName("GTiff");
  GDALDatasetH ds = GDALCreate(driver, file.string().c_str(), w, h, 1, GDT_Float32, nullptr);
  EXPECT_NE(ds, nullptr);
  GDALSetGeoTransform(ds, const_cast<double*>(gt));
  if (srs) {
    OGRSpatialReferenceH ref = OSRNewSpatialReference(nullptr);
    OSRSetFromUserInput(ref, srs);
    GDALSetSpatialRef(ds, ref);
    OSRDestroySpatialReference(ref);
  }
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  if (noData) GDALSetRasterNoDataValue(band, *noData);
  if (heightUnit) GDALSetRasterUnitType(band, heightUnit);
  std::vector<float> px(size_t(w) * h);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) px[size_t(j) * w + i] = value(i, j);
  EXPECT_EQ(GDALRasterIO(band, GF_Write, 0, 0, w, h, px.data(), w, h, GDT_Float32, 0, 0), CE_None);
  GDALClose(ds);
  return file;
}

TEST(HeightFiles, GeoTiffThroughGdal) {
  const auto dir = test::outputDir("height_geotiff");
  // UTM 32N, 25 m east-west and 30 m north-south pixels, a plane with a
  // 6x4 block of nodata.
  const double utm[6] = {500000.0, 25.0, 0.0, 5200000.0, 0.0, -30.0};
  const auto plane = writeGeoTiff(dir / "utm.tif", 65, 33, utm, "EPSG:32632", [](int i, int j) {
    return i >= 20 && i < 26 && j >= 10 && j < 14 ? -9999.0f : 100.0f + 2.0f * float(i) + 1.0f * float(j);
  }, -9999.0);
  auto g = loadHeightField(plane, {});
  ASSERT_TRUE(g.ok()) << g.error().format();
  EXPECT_EQ((*g)->sourceSize(), glm::ivec2(65, 33));
  EXPECT_NEAR((*g)->extent().x, 64.0f * 25.0f, 1e-2f);
  EXPECT_NEAR((*g)->extent().y, 32.0f * 30.0f, 1e-2f);
  EXPECT_GT((*g)->minHeight(), 99.0f) << "the nodata block is filled, not -9999";
  // The plane is kept where the block was (Laplace keeps a plane a plane):
  // the resampled grid's samples over it, against the plane.
  const HeightField& f = **g;
  float worst = 0.0f;
  for (int j = 0; j < f.size(); ++j)
    for (int i = 0; i < f.size(); ++i) {
      const float x = float(i) * 64.0f / float(f.size() - 1), y = float(j) * 32.0f / float(f.size() - 1);
      worst = std::max(worst, std::abs(f.at(i, j) - (100.0f + 2.0f * x + y)));
    }
  std::printf("GeoTIFF plane with a nodata block: largest error %.3f m\n", worst);
  EXPECT_LT(worst, 0.5f);
  // US survey feet, horizontally (EPSG:2263) and vertically (the band's unit).
  const double feet[6] = {1000000.0, 10.0, 0.0, 200000.0, 0.0, -10.0};
  auto ny = loadHeightField(writeGeoTiff(dir / "feet.tif", 33, 33, feet, "EPSG:2263", [](int, int) { return 100.0f; },
                                         std::nullopt, "ft"), {});
  ASSERT_TRUE(ny.ok()) << ny.error().format();
  EXPECT_NEAR((*ny)->spacing().x, 10.0f * 1200.0f / 3937.0f, 1e-3f);
  EXPECT_NEAR((*ny)->minHeight(), 30.48f, 1e-3f);
  // Geographic degrees: 1 arc-second pixels around 47.5 N.
  const double wgs[6] = {8.0, 1.0 / 3600.0, 0.0, 47.5 + 16.0 / 3600.0, 0.0, -1.0 / 3600.0};
  auto geo = loadHeightField(writeGeoTiff(dir / "wgs84.tif", 33, 33, wgs, "EPSG:4326", [](int i, int) { return float(i); }), {});
  ASSERT_TRUE(geo.ok()) << geo.error().format();
  EXPECT_NEAR((*geo)->spacing().y, 111195.0f / 3600.0f, 1e-2f);
  EXPECT_NEAR((*geo)->spacing().x, 111195.0f / 3600.0f * std::cos(47.5f * 3.14159265f / 180.0f), 1e-2f);
  // The scene's spacing overrides the file's.
  HeightFileParams override;
  override.spacing = vec2(5.0f, 0.0f);
  auto mixed = loadHeightField(plane, override);
  ASSERT_TRUE(mixed.ok());
  EXPECT_NEAR((*mixed)->extent().x, 64.0f * 5.0f, 1e-2f);
  EXPECT_NEAR((*mixed)->extent().y, 32.0f * 30.0f, 1e-2f);
}

TEST(HeightFiles, EsriAsciiGridThroughGdal) {
  const auto dir = test::outputDir("height_ascii");
  std::string text = "ncols 5\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 20\nNODATA_value -9999\n";
  text += "10 11 12 13 14\n10 11 -9999 13 14\n10 11 12 13 14\n";
  test::writeFile(dir / "dem.asc", text);
  auto g = loadHeightField(dir / "dem.asc", {});
  ASSERT_TRUE(g.ok()) << g.error().format();
  EXPECT_EQ((*g)->sourceSize(), glm::ivec2(5, 3));
  EXPECT_NEAR((*g)->extent().x, 80.0f, 1e-3f);
  EXPECT_NEAR((*g)->extent().y, 40.0f, 1e-3f);
  EXPECT_NEAR((*g)->minHeight(), 10.0f, 1e-3f);
  EXPECT_NEAR((*g)->maxHeight(), 14.0f, 1e-3f);
  test::writeFile(dir / "empty.asc", "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -1\n-1 -1\n-1 -1\n");
  auto none = loadHeightField(dir / "empty.asc", {});
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().format().find("every sample is nodata"), std::string::npos) << none.error().format();
  test::writeFile(dir / "broken.asc", "ncols 5\nnrows x\n");
  EXPECT_FALSE(loadHeightField(dir / "broken.asc", {}).ok());
  // Heights the renderer cannot hold are refused: a 1e30 sample, or a scale that makes one.
  test::writeFile(dir / "huge.asc", "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n1e30 3\n");
  auto huge = loadHeightField(dir / "huge.asc", {});
  ASSERT_FALSE(huge.ok());
  EXPECT_NE(huge.error().format().find("heights must lie within 1e9 m"), std::string::npos) << huge.error().format();
  HeightFileParams scale;
  scale.heightScale = 1e30f;
  EXPECT_FALSE(loadHeightField(dir / "dem.asc", scale).ok());
}

TEST(HeightFiles, BadFilesAreClearErrors) {
  const auto dir = test::outputDir("height_bad");
  auto message = [](const Result<std::shared_ptr<HeightField>>& r) { return r.ok() ? std::string() : r.error().format(); };
  EXPECT_NE(message(loadHeightField(dir / "missing.png", {})).find("no such file"), std::string::npos);
  std::ofstream(dir / "short.hgt", std::ios::binary) << "abc";
  EXPECT_NE(message(loadHeightField(dir / "short.hgt", {})).find("an SRTM tile has"), std::string::npos);
  std::ofstream(dir / "x.xyz") << "1 2 3";
  EXPECT_NE(message(loadHeightField(dir / "x.xyz", {})).find("unknown height-field format"), std::string::npos);
  std::vector<uint8_t> px(16 * 16, 7);
  auto out = OIIO::ImageOutput::create((dir / "8bit.png").string());
  ASSERT_TRUE(out->open((dir / "8bit.png").string(), OIIO::ImageSpec(16, 16, 1, OIIO::TypeDesc::UINT8)));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
  out->close();
  EXPECT_NE(message(loadHeightField(dir / "8bit.png", {})).find("must be 16-bit"), std::string::npos);
  std::ofstream(dir / "broken.png") << "not a png";
  EXPECT_FALSE(loadHeightField(dir / "broken.png", {}).ok());
}

TEST(HeightFiles, SceneKeysAndErrors) {
  auto parse = [](const std::string& text) {
    return parseScene(text, "scene.json", test::outputDir("height_scene"), fullSceneSchema());
  };
  auto ok = parse(R"({"entities": [{"terrain": {"source": {"procedural": {"size": 65, "spacing": 5}}, "pixelError": 1.5},
                                     "groundFog": {"source": {"valleys": {"level": 100}}, "render": "emissive"}}]})");
  ASSERT_TRUE(ok.ok()) << ok.error().format();
  int found = 0;
  ok->view<Terrain>().each([&](Entity e, const Terrain& t) {
    EXPECT_EQ(t.field->size(), 65);
    EXPECT_FLOAT_EQ(t.pixelError, 1.5f);
    const GroundFog* f = ok->tryGet<GroundFog>(e);
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->render, FogRender::Emissive);
    EXPECT_FLOAT_EQ(f->valleyLevel, 100.0f);
    ++found;
  });
  EXPECT_EQ(found, 1);
  auto expectError = [&](const std::string& text, const std::string& what) {
    auto r = parse(text);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().format().find(what), std::string::npos) << r.error().format();
  };
  expectError(R"({"entities": [{"terrain": {"source": {"procedural": {"size": 100}}}}]})", "2^n + 1");
  expectError(R"({"entities": [{"terrain": {"source": {"procedural": {"size": 65}}, "tileSize": 48}}]})", "power of two");
  expectError(R"({"entities": [{"terrain": {"source": {"file": "nope.png"}}}]})", "no such file");
  expectError(R"({"entities": [{"terrain": {}}]})", "source");
  expectError(R"({"entities": [{"groundFog": {"source": {"valleys": {"level": 1}, "file": "x.png"}}}]})", "exactly one");
  expectError(R"({"entities": [{"terrain": {"source": {"procedural": {"size": 65}}, "minimumAccuracy": 1}}]})", "minimumAccuracy");
}

}  // namespace
}  // namespace nimbus
