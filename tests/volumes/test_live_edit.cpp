// Live-edited volume actors (erosion.h, paper 002): a burr erodes the
// voxels of a displayed actor. An edited actor renders as a fresh actor
// made from the edited voxels does; the frame after an edit shows it;
// only the touched bricks are updated; degenerate burrs change nothing.
#include <gtest/gtest.h>

#include <cmath>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/engine/hash.h"
#include "nimbus/volumes/erosion.h"
#include "volume_test_scene.h"

namespace nimbus {
namespace {

VolumeActor sphereActor(int n = 48) {
  VolumeActor a;
  a.grid = makeSpherePhantom(n, 0.5f);
  a.transferFunction = std::make_shared<TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}, {1.0, vec3(1.0f, 0.9f, 0.8f)}}, {{0.0, 0.0}, {0.3, 0.0}, {1.0, 0.6}}));
  a.tableResolution = 64;
  return a;
}

// Burrs along a short path into the sphere's +z face (volume space).
std::vector<Burr> pathInto(const VolumeGrid& g, int count) {
  std::vector<Burr> burrs;
  const vec3 e = g.extent();
  for (int i = 0; i < count; ++i) {
    const float t = float(i) / float(std::max(1, count - 1));
    burrs.push_back(Burr{vec3(0.05f * e.x, 0.1f * e.y, (0.2f - 0.2f * t) * e.z), 0.12f * e.x, 0.04f * e.x, 1.0f});
  }
  return burrs;
}

uint64_t gridHash(const VolumeGrid& g) {
  Hasher h;
  for (float v : g.values()) h.add(v);
  return h.value;
}

TEST(LiveEdit, AnEditedActorRendersAsAFreshActorOfTheEditedVoxels) {
  VolumeActor a = sphereActor();
  makeEditable(a);
  const std::shared_ptr<VolumeEdits> edits = a.edits;
  const auto range = *a.valueRange;
  auto engine = test::volumeScene(a);
  const FrameImage before = test::renderFrame(*engine, 96, 64, 0.0);
  for (const Burr& b : pathInto(*edits->grid(), 6)) ASSERT_TRUE(edits->submit(b));
  Profiler profile;
  const FrameImage after = test::renderFrame(*engine, 96, 64, 0.0, {}, &profile);
  EXPECT_EQ(test::counter(profile, "volumes/editsApplied"), 6.0);
  EXPECT_FALSE(after.color == before.color) << "positive control: the edit shows";

  // A fresh actor built from the edited voxels, with the same fixed range.
  VolumeActor fresh = sphereActor();
  auto copy = std::make_shared<VolumeGrid>(*edits->grid());
  fresh.grid = copy;
  fresh.valueRange = range;
  auto rebuilt = test::volumeScene(fresh);
  const FrameImage reference = test::renderFrame(*rebuilt, 96, 64, 0.0);
  EXPECT_TRUE(after.color == reference.color) << "edit equals rebuild, bit for bit";
}

TEST(LiveEdit, TheFrameAfterAnEditShowsItAndOnlyTouchedBricksAreUpdated) {
  VolumeActor a = sphereActor(64);
  makeEditable(a);
  const std::shared_ptr<VolumeEdits> edits = a.edits;
  auto engine = test::volumeScene(a);
  Profiler first;
  FrameImage previous = test::renderFrame(*engine, 64, 48, 0.0, {}, &first);
  const double allBricks = test::counter(first, "volumes/bricks");
  ASSERT_GT(allBricks, 100.0);
  const std::vector<Burr> burrs = pathInto(*edits->grid(), 4);
  for (size_t i = 0; i < burrs.size(); ++i) {
    edits->submit(burrs[i]);
    Profiler p;
    const FrameImage now = test::renderFrame(*engine, 64, 48, 0.0, {}, &p);
    EXPECT_EQ(test::counter(p, "volumes/editsApplied"), 1.0) << "frame " << i;
    EXPECT_FALSE(now.color == previous.color) << "the first frame after edit " << i << " shows it";
    const double touched = test::counter(p, "volumes/bricks");
    EXPECT_GT(touched, 0.0);
    EXPECT_LT(touched, 0.2 * allBricks) << "only the bricks the burr touched are rebuilt";
    previous = now;
  }
  // The table is never rebuilt: the range is fixed (no "built" entry after the first frame).
  Profiler last;
  edits->submit(burrs.front());
  test::renderFrame(*engine, 64, 48, 0.0, {}, &last);
  for (const std::string& b : last.lastFrame()->builds)
    EXPECT_EQ(b.find("pre-integration"), std::string::npos) << b;
}

TEST(LiveEdit, DegenerateBurrsChangeNothing) {
  auto grid = makeSpherePhantom(24, 0.5f);
  VolumeGrid& g = *grid;
  const uint64_t h = gridHash(g);
  const float nan = std::nanf("");
  const vec3 e = g.extent();
  for (const Burr& b : {Burr{vec3(0.0f), 0.0f, 0.0f, 1.0f}, Burr{vec3(0.0f), -1.0f, 0.0f, 1.0f},
                        Burr{vec3(0.0f), nan, 0.0f, 1.0f}, Burr{vec3(nan, 0.0f, 0.0f), 0.1f, 0.0f, 1.0f},
                        Burr{vec3(0.0f), 0.1f, 0.0f, 0.0f}, Burr{vec3(0.0f), 0.1f, 0.0f, nan},
                        Burr{vec3(10.0f * e.x, 0.0f, 0.0f), 0.2f * e.x, 0.0f, 1.0f},
                        Burr{vec3(0.0f), INFINITY, 0.0f, 1.0f}}) {
    EXPECT_TRUE(erode(g, b, 0.0f).empty());
  }
  EXPECT_EQ(gridHash(g), h);
  // Strength beyond 1 is 1: the centre's voxel (inside radius - falloff) is removed whole.
  const float lo = g.minValue(), hi = g.maxValue();
  const GridBox box = erode(g, Burr{g.indexToVolume(vec3(12.0f)), 0.2f * e.x, 0.0f, 7.0f}, lo);
  EXPECT_FALSE(box.empty());
  EXPECT_EQ(g.at(12, 12, 12), lo);
  for (float v : g.values()) EXPECT_TRUE(v >= lo && v <= hi);
  // A falloff beyond the radius is the radius: the weight falls from the centre on.
  const GridBox soft = erode(g, Burr{g.indexToVolume(vec3(6.0f)), 0.2f * e.x, 5.0f * e.x, 1.0f}, lo);
  EXPECT_FALSE(soft.empty());
  EXPECT_TRUE(soft.lo.x >= 0 && soft.hi.x <= 23);
}


// The scene format's switch: "editable" gives the actor its own copy of the
// data (another actor of the same file is not edited) and a fixed range.
TEST(LiveEdit, ScenesMakeActorsEditable) {
  Result<Registry> reg = parseScene(R"({"entities": [
      {"name": "a", "volumeActor": {"volume": "phantom:sphere:24", "editable": true, "emptyValue": -1}},
      {"name": "b", "volumeActor": {"volume": "phantom:sphere:24"}}]})", "live.json", ".", fullSceneSchema());
  ASSERT_TRUE(reg.ok()) << reg.error().format();
  const VolumeActor& a = reg->get<VolumeActor>(reg->entities()[0]);
  const VolumeActor& b = reg->get<VolumeActor>(reg->entities()[1]);
  ASSERT_TRUE(a.edits && a.valueRange);
  EXPECT_FALSE(b.edits);
  EXPECT_NE(a.grid, b.grid) << "the editable actor has its own copy";
  EXPECT_EQ(a.edits->grid(), std::const_pointer_cast<VolumeGrid>(a.grid));
  EXPECT_EQ(a.edits->emptyValue(), -1.0f);
  Result<nlohmann::ordered_json> written = writeEntity(*reg, reg->entities()[0], fullSceneSchema(), ".");
  ASSERT_TRUE(written.ok());
  EXPECT_EQ((*written)["volumeActor"]["editable"], true);
  EXPECT_EQ((*written)["volumeActor"]["emptyValue"], -1);
}


// Shading on the fly (paper 002): an editable actor holds no gradient
// volume, and its shaded frames after edits equal a fresh actor's of the
// edited voxels; the paper's faithful square root and the headlight are
// knobs that change the picture.
TEST(LiveEdit, ShadingIsComputedOnTheFlyWithoutAGradientVolume) {
  VolumeActor staticActor = sphereActor();
  staticActor.shading = true;
  Profiler withVolume;
  test::renderFrame(*test::volumeScene(staticActor), 64, 48, 0.0, {}, &withVolume);
  EXPECT_GT(test::counter(withVolume, "volumes/gradientVoxels"), 0.0) << "positive control: a static actor builds one";
  // What --stats prints ("held by volumes: ..."): the derived data by kind
  // and the actors' voxels; the static actor's gradient volume is there.
  auto volumesReport = [](const Engine& engine) {
    for (const ModuleReport& m : engine.moduleReports())
      if (m.name == "volumes") return m;
    return ModuleReport{};
  };
  const size_t voxelBytes = sphereActor().grid->voxelCount() * sizeof(float);
  {
    auto engine = test::volumeScene(staticActor);
    test::renderFrame(*engine, 64, 48, 0.0);
    const ModuleReport r = volumesReport(*engine);
    EXPECT_GE(r.bytes, 3 * voxelBytes / 2) << "positive control: three 16-bit components a voxel of gradients";
    EXPECT_EQ(r.summary.find("gradients 0 bytes"), std::string::npos) << r.summary;
    EXPECT_NE(r.summary.find("1 actor (0 editable)"), std::string::npos) << r.summary;
  }

  for (ShadingGradient mode : {ShadingGradient::LiveOpacity, ShadingGradient::LiveCentral}) {
    VolumeActor a = sphereActor();
    a.shading = true;
    a.shadingGradient = mode;
    makeEditable(a);
    ASSERT_EQ(a.shadingGradient, mode);
    const std::shared_ptr<VolumeEdits> edits = a.edits;
    auto engine = test::volumeScene(a);
    Profiler p;
    const FrameImage before = test::renderFrame(*engine, 64, 48, 0.0, {}, &p);
    EXPECT_EQ(test::counter(p, "volumes/gradientVoxels"), 0.0) << "no gradient volume for live data";
    const ModuleReport r = volumesReport(*engine);
    EXPECT_NE(r.summary.find("gradients 0 bytes"), std::string::npos) << r.summary;
    EXPECT_LT(r.bytes, voxelBytes / 4) << "derived data far below a float a voxel: " << r.summary;
    EXPECT_NE(r.summary.find("1 actor (1 editable) with " + formatBytes(voxelBytes) + " of voxels"), std::string::npos)
        << r.summary;
    for (const Burr& b : pathInto(*edits->grid(), 5)) edits->submit(b);
    const FrameImage after = test::renderFrame(*engine, 64, 48, 0.0);
    EXPECT_FALSE(after.color == before.color);
    VolumeActor fresh = sphereActor();
    fresh.shading = true;
    fresh.shadingGradient = mode;
    fresh.grid = std::make_shared<VolumeGrid>(*edits->grid());
    fresh.valueRange = a.valueRange;
    EXPECT_TRUE(test::renderFrame(*test::volumeScene(fresh), 64, 48, 0.0).color == after.color)
        << "shaded edit equals rebuild, mode " << int(mode);
  }

  // The paper's knobs: its square-root polynomial and its headlight.
  auto render = [&](bool approximate, bool headlight) {
    VolumeActor a = sphereActor();
    a.shading = true;
    a.shadingGradient = ShadingGradient::LiveOpacity;
    a.approximateSqrt = approximate;
    a.headlight = headlight;
    return test::renderFrame(*test::volumeScene(a), 64, 48, 0.0);
  };
  const FrameImage exact = render(false, false);
  EXPECT_FALSE(render(true, false).color == exact.color);
  EXPECT_FALSE(render(false, true).color == exact.color);
  for (const vec3& c : exact.color) EXPECT_TRUE(std::isfinite(c.x) && c.x >= 0.0f);
}


// A scripted erosion path: the state at scene time t is the loaded data
// with every burr up to t, whether the frames came one by one, jumped
// straight to t, or went back in time.
TEST(LiveEdit, AnErosionPathGivesTheSameStateAtATimeWhateverTheFramesBefore) {
  auto makeEngine = [](std::shared_ptr<VolumeEdits>& edits) {
    VolumeActor a = sphereActor(40);
    makeEditable(a);
    ErosionPath path;
    const vec3 e = a.grid->extent();
    path.keys = {{0.0, vec3(0.0f, 0.0f, 0.3f * e.z)}, {2.0, vec3(0.1f * e.x, 0.0f, 0.0f)}, {4.0, vec3(-0.1f * e.x, 0.1f * e.y, -0.1f * e.z)}};
    path.radius = 0.08f * e.x;
    path.falloff = 0.02f * e.x;
    path.rate = 20.0;
    a.erosionPath = std::make_shared<const ErosionPath>(path);
    edits = a.edits;
    return test::volumeScene(a);
  };
  std::shared_ptr<VolumeEdits> stepped, jumped;
  auto a = makeEngine(stepped), b = makeEngine(jumped);
  for (double t = 0.0; t <= 3.0; t += 0.25) test::renderFrame(*a, 32, 24, t);
  Profiler p;
  const FrameImage atThree = test::renderFrame(*b, 32, 24, 3.0, {}, &p);
  EXPECT_EQ(test::counter(p, "volumes/editsApplied"), 61.0) << "burrs at 0, 1/20, ... 3 s";
  EXPECT_EQ(gridHash(*stepped->grid()), gridHash(*jumped->grid()));
  EXPECT_TRUE(test::renderFrame(*a, 32, 24, 3.0).color == atThree.color);
  // Back in time: the loaded data with the burrs up to 1 s.
  test::renderFrame(*a, 32, 24, 1.0);
  std::shared_ptr<VolumeEdits> fresh;
  auto c = makeEngine(fresh);
  test::renderFrame(*c, 32, 24, 1.0);
  EXPECT_EQ(gridHash(*stepped->grid()), gridHash(*fresh->grid()));
  EXPECT_NE(gridHash(*stepped->grid()), gridHash(*jumped->grid())) << "positive control: 1 s is not 3 s";
}

}  // namespace
}  // namespace nimbus
