// The volumeActor scene component: real files and phantoms load, bad input
// gives messages with file and JSON pointer; derived data is built only
// for what a scene uses and released when it is gone.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/engine/components.h"
#include "nimbus/volumes/erosion.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/volume_actor.h"
#include "test_support.h"

namespace nimbus {
namespace {

TEST(VolumeScene, LoadsActorsFromFilesAndPhantoms) {
  const auto dir = test::outputDir("volume_scene");
  ASSERT_TRUE(writeNrrd(*makeSheppLogan(16), dir / "phantom.nrrd", true, VoxelType::UInt8).ok());
  test::writeFile(dir / "tf.json", R"({"format": "nimbus-transfer-function", "colors": [[0, 1, 1, 1]], "opacities": [[0, 0], [1, 0.5]]})");
  test::writeFile(dir / "scene.json", R"({"entities": [
    {"name": "a", "volumeActor": {"volume": "phantom.nrrd", "transferFunction": {"file": "tf.json"}, "mode": "mip"}},
    {"name": "b", "transform": {"scale": 2}, "volumeActor": {"volume": "phantom:torus:24", "transferFunction": {"preset": "ct-bone"},
      "mode": "mixed", "isosurfaces": [{"value": 0.5, "color": [1, 0, 0], "opacity": 0.5}], "shading": true,
      "gradient": "regression3", "step": 0.5, "classification": "preintegrated-fast",
      "cuttingPlanes": [{"normal": [0, 0, 1], "offset": 0.01}]}},
    {"name": "c", "volumeActor": {"volume": "mricron:ch2.nii.gz"}}
  ]})");
  auto reg = loadScene(dir / "scene.json", fullSceneSchema());
  ASSERT_TRUE(reg.ok()) << reg.error().format();
  EXPECT_EQ(reg->count<VolumeActor>(), 3u);
  reg->view<VolumeActor, Name>().each([&](Entity, VolumeActor& a, Name& n) {
    if (n.value == "a") {
      EXPECT_EQ(a.mode, VolumeRenderMode::Mip);
      EXPECT_EQ(a.grid->dims(), glm::ivec3(16));
      EXPECT_NEAR(a.transferFunction->alpha(1.0), 0.5, 1e-9);
    }
    if (n.value == "b") {
      EXPECT_EQ(a.mode, VolumeRenderMode::Mixed);
      EXPECT_EQ(a.classification, Classification::PreintegratedFast);
      EXPECT_EQ(a.gradient, GradientEstimator::Regression3);
      EXPECT_EQ(a.isosurfaces.size(), 1u);
      EXPECT_EQ(a.cuttingPlanes.size(), 1u);
      // A preset without a range is mapped onto the data's robust range.
      EXPECT_NEAR(a.transferFunction->maxValue(), a.grid->robustRange().second, 1e-4);
    }
    if (n.value == "c") {
      EXPECT_EQ(a.grid->dims(), glm::ivec3(181, 217, 181));
    }
  });
}

// Eroded voxels saved as the editor saves them (float NRRD, gzip) and
// loaded back with the actor's fixed range and empty value render as the
// eroded actor did: the spacing comes back exactly and the range is the
// one given. Controls: the erosion changed the picture, and another range
// changes it too (the member is the one in force).
TEST(VolumeScene, SavedErodedVoxelsRenderAsTheyWere) {
  const auto dir = test::outputDir("volume_saved_voxels");
  const std::string rest = R"("editable": true, "shading": true,
     "transferFunction": {"colors": [[0, 0, 0, 0], [220, 1, 0.97, 0.9]], "opacities": [[0, 0], [40, 0], [200, 0.7], [255, 0.9]]})";
  auto scene = [&](const std::string& volume, const std::string& extra) {
    return R"({"entities": [
      {"name": "camera", "transform": {"position": [0, 0.02, 0.3], "lookAt": [0, 0, 0]}, "camera": {"fov": 40, "near": 0.01}},
      {"name": "sun", "sun": {"elevationDegrees": 50, "azimuthDegrees": 30}},
      {"name": "bone", "volumeActor": {"volume": ")" + volume + "\", " + rest + extra + "}}]}";
  };
  test::writeFile(dir / "original.json", scene("phantom:temporal-bone:48", ""));
  auto original = loadScene(dir / "original.json", fullSceneSchema());
  ASSERT_TRUE(original.ok()) << original.error().format();
  std::shared_ptr<VolumeEdits> edits;
  std::pair<float, float> range;
  original->view<VolumeActor>().each([&](Entity, VolumeActor& a) { edits = a.edits, range = *a.valueRange; });
  ASSERT_TRUE(edits);
  std::unique_ptr<Engine> engine = createEngine(std::move(original).value());
  const FrameImage before = test::renderFrame(*engine, 64, 48, 0.0);
  const vec3 e = edits->grid()->extent();
  for (int i = 0; i < 6; ++i) edits->submit(Burr{vec3(0.0f, 0.0f, (0.3f - 0.05f * float(i)) * e.z), 0.2f * e.x, 0.05f * e.x, 1.0f});
  const FrameImage eroded = test::renderFrame(*engine, 64, 48, 0.0);
  ASSERT_FALSE(eroded.color == before.color) << "control: the burrs changed the picture";

  ASSERT_TRUE(writeNrrd(*edits->grid(), dir / "bone.eroded.nrrd", true, VoxelType::Float32).ok());
  char extra[160];
  std::snprintf(extra, sizeof extra, R"(, "emptyValue": %.9g, "valueRange": [%.9g, %.9g])", edits->emptyValue(), range.first, range.second);
  test::writeFile(dir / "saved.json", scene("bone.eroded.nrrd", extra));
  auto saved = loadScene(dir / "saved.json", fullSceneSchema());
  ASSERT_TRUE(saved.ok()) << saved.error().format();
  saved->view<VolumeActor>().each([&](Entity, VolumeActor& a) {
    EXPECT_EQ(a.grid->spacing(), edits->grid()->spacing()) << "the spacing exactly";
    EXPECT_TRUE(a.grid->values() == edits->grid()->values()) << "the voxels exactly";
    EXPECT_EQ(*a.valueRange, range);
    EXPECT_EQ(a.edits->emptyValue(), edits->emptyValue());
  });
  const FrameImage reloaded = test::renderFrame(*createEngine(std::move(saved).value()), 64, 48, 0.0);
  EXPECT_TRUE(reloaded.color == eroded.color) << "the saved voxels render as the eroded actor did";

  std::snprintf(extra, sizeof extra, R"(, "valueRange": [%.9g, %.9g])", range.first, 2.0f * range.second);
  test::writeFile(dir / "wide.json", scene("bone.eroded.nrrd", extra));
  auto wide = loadScene(dir / "wide.json", fullSceneSchema());
  ASSERT_TRUE(wide.ok()) << wide.error().format();
  EXPECT_FALSE(test::renderFrame(*createEngine(std::move(wide).value()), 64, 48, 0.0).color == eroded.color)
      << "control: the range given is the one the tables span";
}

// Time-varying actors in scenes (trle.h): a numbered pattern of NRRD
// files or a procedural series, played at framesPerSecond; the frame at a
// scene time is that file's data. Bad series give messages naming the file.
TEST(VolumeScene, TimeVaryingActorsPlayNumberedFilesAndPhantoms) {
  const auto dir = test::outputDir("volume_series");
  const auto series = makeMovingballSeries(16, 4);
  ASSERT_TRUE(series.ok());
  for (size_t f = 0; f < 4; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "scan_%02d.nrrd", int(f) + 1);
    ASSERT_TRUE(writeNrrd(*(*series)->decode(f), dir / name, true, VoxelType::UInt8).ok());
  }
  test::writeFile(dir / "scene.json", R"({"entities": [
    {"name": "camera", "transform": {"position": [0, 0, 0.5], "lookAt": [0, 0, 0]}, "camera": {"fov": 40, "near": 0.01}},
    {"name": "files", "volumeActor": {"series": {"files": "scan_%02d.nrrd", "first": 1, "frames": 4}, "framesPerSecond": 2, "loop": false}},
    {"name": "fireball", "volumeActor": {"series": {"procedural": "fireball", "size": 24, "frames": 5}}}]})");
  auto reg = loadScene(dir / "scene.json", fullSceneSchema());
  ASSERT_TRUE(reg.ok()) << reg.error().format();
  std::unique_ptr<Engine> engine = createEngine(std::move(reg).value());
  test::renderFrame(*engine, 16, 16, 1.0);  // frame 2 of the files (2 a second), frame 0 + 10 of the fireball, looped
  engine->registry().view<VolumeActor, Name>().each([&](Entity, const VolumeActor& a, const Name& n) {
    ASSERT_TRUE(a.series);
    if (n.value == "files") {
      EXPECT_EQ(a.series->series()->frames(), 4u);
      EXPECT_EQ(a.series->frame(), 2u);
      EXPECT_FALSE(a.series->loops());
      EXPECT_TRUE(a.grid->values() == (*series)->decode(2)->values()) << "the third file's voxels";
    } else {
      EXPECT_EQ(a.series->series()->frames(), 5u);
      EXPECT_EQ(a.series->frame(), 0u) << "10 frames a second by default, looped: frame 10 of 5 is 0";
    }
  });

  std::filesystem::copy_file(dir / "scan_01.nrrd", dir / "big_01.nrrd", std::filesystem::copy_options::overwrite_existing);
  ASSERT_TRUE(writeNrrd(*makeSpherePhantom(20), dir / "big_02.nrrd", false, VoxelType::UInt8).ok());
  struct Case {
    const char* actor;
    const char* fragment;
  } cases[] = {
      {R"({"series": {"files": "scan_%02d.nrrd", "first": 1, "frames": 5}})", "scan_05.nrrd: frame 4 of the series (number 5 of 'scan_%02d.nrrd') is missing"},
      {R"({"series": {"files": "big_%02d.nrrd", "first": 1, "frames": 2}})", "big_02.nrrd: frame 1 is 20x20x20, the series' first frame 16x16x16"},
      {R"({"series": {"files": "scan_%s.nrrd"}})", "a frame pattern takes one integer as %d or %0Nd"},
      {R"({"series": {"files": "scan.nrrd"}})", "takes exactly one %d or %0Nd"},
      {R"({"series": {"procedural": "smoke"}})", "unknown series phantom (fireball, movingball, lesion)"},
      {R"({"series": {"procedural": "fireball", "files": "a_%d.nrrd"}})", "give one of 'procedural'"},
      {R"({"volume": "phantom:sphere:8", "series": {"procedural": "fireball", "size": 8}})", "give 'volume' or 'series', not both"},
      {R"({"series": {"procedural": "fireball", "size": 8}, "editable": true})", "a time-varying actor (series) cannot be editable"},
      {R"({"series": {"procedural": "fireball", "size": 8}, "framesPerSecond": 0})", "framesPerSecond: must be in (0, 1000]"},
      {R"({"series": {"procedural": "fireball", "size": 1024, "frames": 100000}})", "more than 2^33 voxel-frames"},
      {R"({"series": {"procedural": "fireball", "size": 8, "frames": 1e999}})", "1e999"},
  };
  for (const Case& c : cases) {
    test::writeFile(dir / "bad.json", std::string(R"({"entities": [{"volumeActor": )") + c.actor + "}]}");
    auto r = loadScene(dir / "bad.json", fullSceneSchema());
    ASSERT_FALSE(r.ok()) << c.actor;
    EXPECT_NE(r.error().format().find(c.fragment), std::string::npos) << "expected '" << c.fragment << "' in:\n" << r.error().format();
  }
}

TEST(VolumeScene, BadActorsGiveMessages) {
  struct Case {
    const char* actor;
    const char* fragment;
  };
  const Case cases[] = {
      {R"({})", "/entities/0/volumeActor: missing key 'volume'"},
      {R"({"volume": "nope.nrrd"})", "/entities/0/volumeActor/volume: "},
      {R"({"volume": "phantom:cube"})", "unknown phantom 'cube'"},
      {R"({"volume": "phantom:sphere:16", "mode": "raycast"})", "/entities/0/volumeActor/mode: unknown value 'raycast'"},
      {R"({"volume": "phantom:sphere:16", "mode": "isosurface"})", "/entities/0/volumeActor/isosurfaces: mode 'isosurface' needs at least one isosurface"},
      {R"({"volume": "phantom:sphere:16", "step": 0})", "/entities/0/volumeActor/step: must be in [0.01, 16]"},
      {R"({"volume": "phantom:sphere:16", "transferFunction": {"preset": "bone"}})", "/entities/0/volumeActor/transferFunction/preset: unknown value 'bone'"},
      {R"({"volume": "phantom:sphere:16", "transferFunction": {"file": "missing.json"}})", "/entities/0/volumeActor/transferFunction/file: "},
      {R"({"volume": "phantom:sphere:16", "isosurfaces": [{"colour": [1, 1, 1]}]})", "/entities/0/volumeActor/isosurfaces/0: missing key 'value'"},
      {R"({"volume": "phantom:sphere:16", "gradient": "sobel"})", "/entities/0/volumeActor/gradient: unknown value 'sobel'"},
      {R"({"volume": "phantom:sphere:16", "sampling": 2})", "/entities/0/volumeActor/sampling: unknown key 'sampling'"},
  };
  const auto dir = test::outputDir("volume_scene_bad");
  for (const Case& c : cases) {
    const std::string text = std::string(R"({"entities": [{"volumeActor": )") + c.actor + "}]}";
    auto r = parseScene(text, "scene.json", dir, fullSceneSchema());
    ASSERT_FALSE(r.ok()) << c.actor;
    EXPECT_NE(r.error().format().find(c.fragment), std::string::npos)
        << "expected '" << c.fragment << "' in:\n" << r.error().format();
  }
}

TEST(VolumeScene, DerivedDataOnlyForWhatTheSceneUses) {
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{vec3(0, 0, 2), quat(1, 0, 0, 0), vec3(1)});
  r.emplace<Camera>(cam);
  auto engine = std::make_unique<Engine>(std::move(r));
  auto resources = registerVolumesSystems(*engine);
  // No volume actor: nothing is built or held.
  test::renderFrame(*engine, 16, 16, 0.0);
  EXPECT_EQ(resources->entryCount(), 0u);
  EXPECT_EQ(resources->bytesHeld(), 0u);
  // An unshaded DVR actor: a table, bricks, empty flags and the kernels'
  // look at its voxels (the phantom's are not integers: no compact copy,
  // an entry of no bytes); no gradients.
  VolumeActor a;
  a.grid = makeSheppLogan(24);
  a.transferFunction = std::make_shared<TransferFunction>(transferFunctionPreset("ct-bone").value());
  const Entity v = engine->registry().create();
  engine->registry().emplace<VolumeActor>(v, a);
  test::renderFrame(*engine, 16, 16, 0.0);
  EXPECT_EQ(resources->entryCount(), 4u);
  EXPECT_GT(resources->bytesHeld(), 0u);
  // Shading adds gradients; a second frame builds nothing new.
  engine->registry().get<VolumeActor>(v).shading = true;
  test::renderFrame(*engine, 16, 16, 0.0);
  EXPECT_EQ(resources->entryCount(), 5u);
  // Without the actor, the next frames release everything.
  engine->registry().destroy(v);
  test::renderFrame(*engine, 16, 16, 0.0);
  test::renderFrame(*engine, 16, 16, 0.0);
  EXPECT_EQ(resources->entryCount(), 0u);
  EXPECT_EQ(resources->bytesHeld(), 0u);
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// The cut-away head (builtin:volume-head-cutaway): facing the cut, the
// section's tissues (brain, skull, scalp) make a structured picture where
// the uncut head shows a smooth skin surface. Measured on Colin27 (ch2) at
// 96x96: the luminance's standard deviation over the middle ninth,
// relative to its mean, is printed; the cut raises it well above the skin's.
// Measured: 0.638 cut, 0.338 uncut (1.89x); the bound leaves 20 %.
constexpr double kCutawayContrast = 1.5;

double centreDeviation(const FrameImage& f) {
  double sum = 0.0, sq = 0.0;
  int n = 0;
  for (int y = f.height / 3; y < 2 * f.height / 3; ++y)
    for (int x = f.width / 3; x < 2 * f.width / 3; ++x) {
      const vec3 c = f.color[size_t(y) * size_t(f.width) + size_t(x)];
      const double l = 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
      sum += l;
      sq += l * l;
      ++n;
    }
  const double mean = sum / n;
  return std::sqrt(std::max(0.0, sq / n - mean * mean)) / std::max(mean, 1e-9);
}

TEST(VolumeScene, CutawayShowsTheSectionWhereTheHeadShowsSkin) {
  if (mricronTemplate("ch2.nii.gz").empty()) GTEST_SKIP() << "needs mricron-data's ch2.nii.gz";
  Registry cut = makeVolumeHeadScene(true);
  Registry whole = makeVolumeHeadScene(true);
  whole.view<VolumeActor>().each([](Entity, VolumeActor& a) { a.cuttingPlanes.clear(); });
  auto a = createEngine(std::move(cut)), b = createEngine(std::move(whole));
  const double dCut = centreDeviation(test::renderFrame(*a, 96, 96, 4.0));
  const double dWhole = centreDeviation(test::renderFrame(*b, 96, 96, 4.0));
  std::printf("relative luminance deviation over the centre: cut %.3f, uncut %.3f\n", dCut, dWhole);
  EXPECT_GT(dCut, kCutawayContrast * dWhole);
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// The peer scenes (builtin:vtk-*) stop a ray where VTK's fixed-point
// mapper does, at a remaining transmittance of 255/32767, instead of at
// nimbus's default 1/512: the same work as VTK's. Positive control: fewer
// samples. What it costs: behind that transmittance the rest of a ray adds
// at most the cut times its brightest radiance per unit opacity (the grey
// ramp's 1, emission 1, a black background), so no pixel moves by more.
TEST(VolumeScene, PeerScenesTerminateWhereVtkDoes) {
  Registry vtk = makeVtkPeerScene(VolumeRenderMode::Dvr, false);
  Registry ours = makeVtkPeerScene(VolumeRenderMode::Dvr, false);
  float cut = 0.0f, brightest = 0.0f;
  vtk.view<VolumeActor>().each([&](Entity, const VolumeActor& a) {
    cut = a.terminationTransmittance;
    brightest = a.emission;
  });
  EXPECT_EQ(cut, kVtkTerminationTransmittance);
  ours.view<VolumeActor>().each([](Entity, VolumeActor& a) { a.terminationTransmittance = VolumeActor{}.terminationTransmittance; });
  auto a = createEngine(std::move(vtk)), b = createEngine(std::move(ours));
  Profiler pa, pb;
  const FrameImage fa = test::renderFrame(*a, 64, 64, 0.0, {}, &pa);
  const FrameImage fb = test::renderFrame(*b, 64, 64, 0.0, {}, &pb);
  const double sa = test::counter(pa, "volumes/samples"), sb = test::counter(pb, "volumes/samples");
  float largest = 0.0f;
  for (size_t i = 0; i < fa.color.size(); ++i)
    for (int c = 0; c < 3; ++c) largest = std::max(largest, std::abs(fa.color[i][c] - fb.color[i][c]));
  std::printf("VTK's termination: %.0f samples against %.0f (%.3f); largest change %.5f (bound %.5f)\n", sa, sb, sa / sb,
              largest, cut * brightest);
  EXPECT_LT(sa, sb);
  EXPECT_GT(largest, 0.0f);
  EXPECT_LE(largest, cut * brightest);
}

}  // namespace
}  // namespace nimbus
