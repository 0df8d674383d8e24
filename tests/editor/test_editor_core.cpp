// The editor's headless parts: the transfer-function model (every edit a
// user makes, and the edits it refuses), the histogram, the saved document
// (atomic, with backups, refusing a file changed on disk), and the render
// thread (commands applied between frames, preview before final, picking,
// an edit changing the picture only where the data has the edited values).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>
#include <utility>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/editor/document.h"
#include "nimbus/editor/render_service.h"
#include "nimbus/editor/tf_edit.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/volumes/volume_actor.h"
#include "test_support.h"
#include "../volumes/volume_test_scene.h"

namespace nimbus {
namespace {

namespace fs = std::filesystem;

TransferFunction ramp() {
  return *TransferFunction::create({{0.0, vec3(0.2f)}, {1.0, vec3(1.0f)}}, {{0.0, 0.0}, {0.5, 0.1}, {1.0, 0.8}});
}

TEST(TfEdit, PointsAreAddedMovedAndDeletedInOrder) {
  TfEditModel m(ramp(), 0.0, 1.0);
  ASSERT_TRUE(m.addOpacityPoint(0.25, 0.3).ok());
  ASSERT_EQ(m.opacity().size(), 4u);
  EXPECT_DOUBLE_EQ(m.opacity()[1].value, 0.25);  // sorted in
  // A drag cannot pass a neighbour, and alpha is clamped.
  ASSERT_TRUE(m.moveOpacityPoint(1, 0.9, 1.7).ok());
  EXPECT_DOUBLE_EQ(m.opacity()[1].value, 0.5);
  EXPECT_DOUBLE_EQ(m.opacity()[1].alpha, 1.0);
  ASSERT_TRUE(m.removeOpacityPoint(1).ok());
  Result<TransferFunction> tf = m.build();
  ASSERT_TRUE(tf.ok());
  EXPECT_NEAR(tf->alpha(0.5), 0.1, 1e-12);
  ASSERT_TRUE(m.setColor(0, vec3(1, 0, 0)).ok());
  EXPECT_EQ(m.build()->color(0.0), vec3(1, 0, 0));
}

TEST(TfEdit, EditsThatLeaveNoFunctionAreRefusedAndChangeNothing) {
  TfEditModel m(ramp(), 0.0, 1.0);
  ASSERT_TRUE(m.removeOpacityPoint(0).ok());
  const auto before = m.opacity();
  // Deleting every control point stops at two, with a message.
  const Status s = m.removeOpacityPoint(0);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().format().find("at least two opacity points"), std::string::npos) << s.error().format();
  EXPECT_EQ(m.opacity().size(), before.size());
  const Status inverted = m.setRange(5.0, 1.0);
  ASSERT_FALSE(inverted.ok());
  EXPECT_NE(inverted.error().format().find("inverted range"), std::string::npos);
  const Status zero = m.setRange(2.0, 2.0);
  ASSERT_FALSE(zero.ok());
  EXPECT_NE(zero.error().format().find("zero-width"), std::string::npos);
  EXPECT_FALSE(m.windowLevel(0.0, 0.0).ok());
  EXPECT_FALSE(m.addOpacityPoint(std::nan(""), 0.5).ok());
  EXPECT_FALSE(m.removeColorStop(0).ok() && m.removeColorStop(0).ok()) << "the last colour stop stays";
  for (size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(m.opacity()[i].value, before[i].value);
    EXPECT_EQ(m.opacity()[i].alpha, before[i].alpha);
  }
  EXPECT_TRUE(m.build().ok());
}

TEST(TfEdit, WindowLevelMovesAndWidensTheWholeFunction) {
  TfEditModel m(ramp(), 0.0, 1.0);
  ASSERT_TRUE(m.windowLevel(0.5, 2.0).ok());
  EXPECT_DOUBLE_EQ(m.pointsLo(), 0.5);
  EXPECT_DOUBLE_EQ(m.pointsHi(), 2.5);
  EXPECT_DOUBLE_EQ(m.opacity()[1].value, 1.5);  // the middle point stays in the middle
  EXPECT_NEAR(m.build()->alpha(1.5), 0.1, 1e-12);
}

TEST(TfEdit, PowerScaleGivesTheBottomOfTheAxisMostOfItsHeight) {
  OpacityScale s;
  s.power = true;
  EXPECT_NEAR(s.toScreen(0.001), 0.1, 1e-6);  // alpha 0.001 a tenth of the way up at gamma 3
  for (double a : {0.0, 0.01, 0.3, 1.0}) EXPECT_NEAR(s.fromScreen(s.toScreen(a)), a, 1e-6);
  s.power = false;
  EXPECT_FLOAT_EQ(s.toScreen(0.3), 0.3f);
}

TEST(TfEdit, HistogramCountsEveryVoxel) {
  auto grid = makeSpherePhantom(32);
  const Histogram h = computeHistogram(*grid, 64, grid->minValue(), grid->maxValue());
  uint64_t total = 0;
  for (uint64_t c : h.counts) total += c;
  EXPECT_EQ(total, grid->voxelCount());
  EXPECT_GT(h.counts.front(), 0u);  // the background
  EXPECT_EQ(h.height(0, false) <= 1.0f, true);
  // The log scale lifts small bins.
  for (size_t i = 0; i < h.counts.size(); ++i) {
    if (h.counts[i] > 0 && h.counts[i] < h.peak()) {
      EXPECT_GT(h.height(i, true), h.height(i, false));
    }
  }
}

// ------------------------------------------------------------ document

const char* kScene = R"({"format": "nimbus-scene", "version": 1, "entities": [
  {"name": "camera", "transform": {"position": [0, 0, 2.2]}, "camera": {"fov": 40}},
  {"name": "sun", "sun": {"elevationDegrees": 50}},
  {"name": "sky", "sky": {}},
  {"name": "ball", "transform": {"scale": 5}, "volumeActor": {"volume": "phantom:sphere:32", "transferFunction": {"preset": "ct-bone"}}}
]}
)";

TEST(SceneDocument, SavesEditsBesideTheSceneWithBackupsAndReloads) {
  const fs::path dir = test::outputDir("editor_document");
  const fs::path scene = dir / "scene.json";
  test::writeFile(scene, kScene);
  Result<SceneDocument> doc = SceneDocument::open(scene);
  ASSERT_TRUE(doc.ok()) << doc.error().format();
  TransferFunction edited = ramp();
  doc->setTransferFunction(3, edited);
  Result<CameraPathCurve> path = CameraPathCurve::create(
      {{0.0, vec3(0, 0, 2.2), std::nullopt, vec3(0.0f)}, {1.0, vec3(0.5f, 0, 2.2f), std::nullopt, vec3(0.0f)}});
  ASSERT_TRUE(path.ok());
  doc->setCameraPath(0, *path);
  EXPECT_TRUE(doc->dirty());
  const Status saved = doc->save();
  ASSERT_TRUE(saved.ok()) << saved.error().format();
  EXPECT_FALSE(doc->dirty());
  EXPECT_TRUE(fs::exists(dir / "scene.json.bak")) << "the version replaced is kept";
  EXPECT_TRUE(fs::exists(dir / "scene.ball.tf.json"));
  EXPECT_TRUE(fs::exists(dir / "scene.path.json"));
  // The saved scene loads, with the edited function and the path.
  Result<Registry> reg = loadScene(scene, fullSceneSchema());
  ASSERT_TRUE(reg.ok()) << reg.error().format();
  bool found = false;
  reg->view<VolumeActor>().each([&](Entity, const VolumeActor& a) {
    found = true;
    EXPECT_EQ(a.transferFunction->hash(), edited.hash());
  });
  EXPECT_TRUE(found);
  EXPECT_EQ(reg->count<CameraPath>(), 1u);
  // Saving again keeps the previous save as the backup.
  doc->setTransferFunction(3, *transferFunctionPreset("grey-ramp"));
  ASSERT_TRUE(doc->save().ok());
  std::ifstream backup(dir / "scene.json.bak");
  std::string text((std::istreambuf_iterator<char>(backup)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("scene.ball.tf.json"), std::string::npos) << "the backup is the first save";
}

TEST(SceneDocument, RefusesToOverwriteAFileChangedOnDiskUnlessAsked) {
  const fs::path dir = test::outputDir("editor_document_changed");
  const fs::path scene = dir / "scene.json";
  test::writeFile(scene, kScene);
  Result<SceneDocument> doc = SceneDocument::open(scene);
  ASSERT_TRUE(doc.ok());
  doc->setTransferFunction(3, ramp());
  // Someone else writes the file meanwhile (a later modification time).
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const std::string theirs = std::string(kScene) + " ";
  test::writeFile(scene, theirs);
  fs::last_write_time(scene, fs::last_write_time(scene) + std::chrono::seconds(2));
  const Status refused = doc->save();
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().format().find("changed on disk"), std::string::npos) << refused.error().format();
  std::ifstream in(scene);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()), theirs)
      << "their version is untouched";
  EXPECT_TRUE(doc->save({}, true).ok());
  EXPECT_TRUE(fs::exists(dir / "scene.json.bak"));
}

TEST(SceneDocument, AFailedSaveLosesNothing) {
  const fs::path dir = test::outputDir("editor_document_fail");
  const fs::path scene = dir / "scene.json";
  test::writeFile(scene, kScene);
  // A side file that cannot be written (a folder is in its place): the save
  // stops before the scene is replaced.
  fs::create_directories(dir / "scene.ball.tf.json");
  Result<SceneDocument> doc = SceneDocument::open(scene);
  ASSERT_TRUE(doc.ok());
  doc->setTransferFunction(3, ramp());
  EXPECT_FALSE(doc->save().ok());
  std::ifstream in(scene);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()), kScene);
  EXPECT_TRUE(doc->dirty());
  // A built-in scene without a file name: a clear message, not a crash.
  SceneDocument builtin = SceneDocument::builtin("volume-head");
  const Status s = builtin.save();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().format().find("save it under a name"), std::string::npos);
}

// A built-in scene saves as its base plus the edits, and loads as the
// built-in scene with those edits: the same picture as the edited scene.
TEST(SceneDocument, BuiltInScenesSaveAsTheirBaseWithTheEdits) {
  const fs::path dir = test::outputDir("editor_document_builtin");
  Registry base = std::move(makeBuiltinScene("volume-head")).value();
  Entity actor, camera;
  std::string actorName;
  for (Entity e : base.entities()) {
    if (base.has<VolumeActor>(e)) actor = e;
    if (base.has<Camera>(e)) camera = e;
  }
  ASSERT_TRUE(actor.valid() && camera.valid());
  if (const Name* n = base.tryGet<Name>(actor)) actorName = n->value;
  const VolumeActor& a = base.get<VolumeActor>(actor);
  const TransferFunction edited = transferFunctionPreset("ct-bone")->rescaled(0, 1, a.grid->minValue(), a.grid->maxValue());
  SceneDocument doc = SceneDocument::builtin("volume-head");
  doc.setTransferFunction(actor.index, edited, actorName);
  Result<CameraPathCurve> path = CameraPathCurve::create(
      {{0.0, vec3(0, 0.1f, 0.6f), std::nullopt, vec3(0.0f)}, {2.0, vec3(0.3f, 0.1f, 0.6f), std::nullopt, vec3(0.0f)}});
  doc.setCameraPath(camera.index, *path, "camera");
  // An inspector edit of the actor's knobs goes into the same edit as its
  // transfer function.
  doc.setComponent(actor.index, VolumeActor::kName, {{"step", 2.0}, {"shading", false}}, actorName, true);
  const Status saved = doc.save(dir / "head.json");
  ASSERT_TRUE(saved.ok()) << saved.error().format();
  Result<Registry> loaded = loadScene(dir / "head.json", fullSceneSchema());
  ASSERT_TRUE(loaded.ok()) << loaded.error().format();
  // The loaded scene is the built-in one with the edits...
  EXPECT_EQ(loaded->entityCount(), base.entityCount());
  EXPECT_EQ(loaded->get<VolumeActor>(actor).transferFunction->hash(), edited.hash());
  EXPECT_EQ(loaded->get<VolumeActor>(actor).stepVoxels, 2.0f);
  EXPECT_FALSE(loaded->get<VolumeActor>(actor).shading);
  ASSERT_TRUE(loaded->has<CameraPath>(camera));
  EXPECT_EQ(loaded->get<CameraPath>(camera).curve->keys().size(), 2u);
  // ... and renders what the edited built-in scene renders.
  base.get<VolumeActor>(actor).transferFunction = std::make_shared<TransferFunction>(edited);
  base.get<VolumeActor>(actor).stepVoxels = 2.0f;
  base.get<VolumeActor>(actor).shading = false;
  base.get<CameraPath>(camera).curve = std::make_shared<CameraPathCurve>(*path);
  auto a1 = createEngine(std::move(base)), a2 = createEngine(std::move(loaded).value());
  const FrameImage f1 = test::renderFrame(*a1, 64, 48, 1.0), f2 = test::renderFrame(*a2, 64, 48, 1.0);
  EXPECT_EQ(imageDigest(f1), imageDigest(f2));
  // Positive control: without the edits the picture differs.
  auto plain = createEngine(std::move(makeBuiltinScene("volume-head")).value());
  EXPECT_NE(imageDigest(test::renderFrame(*plain, 64, 48, 1.0)), imageDigest(f1));
  // A second save keeps one edit per component (no duplicates).
  ASSERT_TRUE(doc.save().ok());
  std::ifstream in(dir / "head.json");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(std::count(text.begin(), text.end(), '{') , std::count(text.begin(), text.end(), '}'));
  size_t edits = 0;
  for (size_t p = text.find("\"entity\""); p != std::string::npos; p = text.find("\"entity\"", p + 1)) ++edits;
  EXPECT_EQ(edits, 2u);
}

// Bad edits of a base scene are errors with their place.
TEST(SceneDocument, BaseSceneEditsAreChecked) {
  const fs::path dir = test::outputDir("editor_document_base_bad");
  test::writeFile(dir / "a.json", R"({"format": "nimbus-scene", "version": 1, "base": "builtin:volume-head",
    "edits": [{"entity": 999, "cameraPath": {}}, {"entity": 0, "name": "not its name"}]})");
  Result<Registry> r = loadScene(dir / "a.json", fullSceneSchema());
  ASSERT_FALSE(r.ok());
  const std::string m = r.error().format();
  EXPECT_NE(m.find("/edits/0/entity"), std::string::npos) << m;
  EXPECT_NE(m.find("/edits/1/name"), std::string::npos) << m;
  test::writeFile(dir / "b.json", R"({"format": "nimbus-scene", "version": 1, "base": "builtin:nope", "edits": []})");
  Result<Registry> b = loadScene(dir / "b.json", fullSceneSchema());
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().format().find("unknown built-in scene 'nope'"), std::string::npos) << b.error().format();
}

// ------------------------------------------------------------ render thread

// Every frame the service publishes (observed on its thread).
struct Frames {
  std::mutex mutex;
  std::vector<PublishedFrame> seen;
  std::vector<PublishedFrame> take() {
    std::lock_guard<std::mutex> lock(mutex);
    return std::exchange(seen, {});
  }
};

// Waits until the service is idle with a final frame of every command.
std::vector<PublishedFrame> collect(RenderService& service, Frames& frames, PublishedFrame& latest) {
  EXPECT_TRUE(service.waitIdle(120.0));
  EXPECT_TRUE(service.takeFrame(latest));
  return frames.take();
}

TEST(RenderService, EditsShowInAPreviewThenFinalAndOnlyWhereTheDataHasTheEditedValues) {
  VolumeActor a;
  a.grid = makeSpherePhantom(48, 0.5f);
  a.transferFunction = std::make_shared<TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}, {1.0, vec3(1.0f)}}, {{0.0, 0.0}, {0.4, 0.0}, {1.0, 0.3}}));
  a.tableResolution = 64;
  auto engine = test::volumeScene(a);
  RenderService service(std::move(engine), RenderSettings{}, 0.5f);
  Frames frames;
  service.observe([&](const PublishedFrame& f) {
    std::lock_guard<std::mutex> lock(frames.mutex);
    frames.seen.push_back(f);
  });
  ViewRequest view;
  view.width = 96;
  view.height = 64;
  service.setView(view);
  PublishedFrame latest;
  const std::vector<PublishedFrame> first = collect(service, frames, latest);
  ASSERT_EQ(first.size(), 2u) << "one preview, then one final frame";
  ASSERT_EQ(latest.state, RenderState::Final);
  EXPECT_EQ(latest.width, 96);
  EXPECT_EQ(first.front().state, RenderState::Preview);
  EXPECT_EQ(first.front().width, 48) << "positive control: the preview renders a quarter of the pixels";
  const PublishedFrame before = latest;

  // Pick the centre: the volume actor (its bounds); the corner: nothing (sky).
  std::optional<PickHit> centre, corner;
  service.pick(0.5f, 0.5f, [&](const PickHit& h) { centre = h; });
  service.pick(0.01f, 0.01f, [&](const PickHit& h) { corner = h; });
  for (int i = 0; i < 2000 && !(centre && corner); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_TRUE(centre && corner);
  ASSERT_TRUE(centre->hit);
  EXPECT_TRUE(centre->medium);
  const Entity volume = [&] {
    for (const EntitySummary& s : service.entities())
      for (const std::string& c : s.components)
        if (c == VolumeActor::kName) return s.entity;
    return Entity{};
  }();
  EXPECT_EQ(centre->entity, volume.index);
  EXPECT_FALSE(corner->hit);

  // An edit of the opacity where the sphere's values are (near 1).
  auto edited = std::make_shared<const TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}, {1.0, vec3(1.0f, 0.3f, 0.2f)}}, {{0.0, 0.0}, {0.4, 0.0}, {1.0, 0.9}}));
  const uint64_t id = service.post([edited, volume](Engine& e) { e.registry().get<VolumeActor>(volume).transferFunction = edited; });
  const std::vector<PublishedFrame> after = collect(service, frames, latest);
  ASSERT_EQ(after.size(), 2u);
  EXPECT_EQ(after.front().state, RenderState::Preview);
  EXPECT_GE(after.front().commandsApplied, id) << "the first frame after the edit shows it";
  EXPECT_NE(after.front().rgb, first.front().rgb) << "and the preview changed";
  ASSERT_EQ(latest.state, RenderState::Final);
  // Changed over the sphere, and nowhere else: pixels whose ray misses the
  // sphere's values (the background, where the TF is unchanged at 0) stay
  // bit-identical.
  size_t changed = 0, unchangedOutside = 0, outside = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 96; ++x) {
      const size_t i = (size_t(y) * 96 + size_t(x)) * 3;
      const bool differs = before.rgb[i] != latest.rgb[i] || before.rgb[i + 1] != latest.rgb[i + 1] ||
                           before.rgb[i + 2] != latest.rgb[i + 2];
      const float dx = (float(x) + 0.5f - 48.0f) / 32.0f, dy = (float(y) + 0.5f - 32.0f) / 32.0f;
      if (dx * dx + dy * dy < 0.15f) changed += differs;
      if (dx * dx + dy * dy > 1.2f) {
        ++outside;
        unchangedOutside += !differs;
      }
    }
  EXPECT_GT(changed, 50u) << "the sphere's pixels changed";
  EXPECT_EQ(unchangedOutside, outside) << "pixels away from the sphere did not";
}


// A change while a full-quality frame renders cancels that frame (its
// remaining tiles are skipped): the out-of-date frame is never published,
// the change shows at the next preview, and the final frame that follows
// is the one an uninterrupted render of the changed scene gives.
TEST(RenderService, AChangeCancelsTheFullFrameInProgress) {
  auto makeEngine = [] {
    VolumeActor a;
    a.grid = makeSpherePhantom(48, 0.5f);
    a.transferFunction = std::make_shared<TransferFunction>(
        *TransferFunction::create({{0.0, vec3(1.0f)}, {1.0, vec3(1.0f)}}, {{0.0, 0.0}, {0.4, 0.0}, {1.0, 0.3}}));
    return test::volumeScene(a);
  };
  auto edited = std::make_shared<const TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}, {1.0, vec3(0.2f, 0.3f, 1.0f)}}, {{0.0, 0.0}, {0.4, 0.0}, {1.0, 0.8}}));
  auto edit = [edited](Engine& e) {
    e.registry().view<VolumeActor>().each([&](Entity, VolumeActor& a) { a.transferFunction = edited; });
  };
  RenderSettings settings;
  settings.samplesPerPixel = 4;  // a long full-quality frame (the preview takes one sample)
  ViewRequest view;
  view.width = 480;
  view.height = 320;

  RenderService service(makeEngine(), settings, 0.25f);
  Frames frames;
  service.observe([&](const PublishedFrame& f) {
    std::lock_guard<std::mutex> lock(frames.mutex);
    frames.seen.push_back(f);
  });
  service.setView(view);
  for (int i = 0; i < 600000 && service.state() != RenderState::Refining; ++i)
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  ASSERT_EQ(service.state(), RenderState::Refining);
  const uint64_t id = service.post(edit);
  PublishedFrame latest;
  const std::vector<PublishedFrame> seen = collect(service, frames, latest);
  EXPECT_GE(service.refinementsCancelled(), 1u) << "positive control: the full frame in progress was stopped";
  for (const PublishedFrame& f : seen)
    EXPECT_FALSE(f.state == RenderState::Final && f.commandsApplied < id) << "an out-of-date final frame was published";
  ASSERT_EQ(latest.state, RenderState::Final);
  EXPECT_GE(latest.commandsApplied, id);

  // The same final frame as a service that was never interrupted.
  RenderService plain(makeEngine(), settings, 0.25f);
  plain.post(edit);
  plain.setView(view);
  ASSERT_TRUE(plain.waitIdle(120.0));
  PublishedFrame reference;
  ASSERT_TRUE(plain.takeFrame(reference));
  EXPECT_EQ(plain.refinementsCancelled(), 0u);
  EXPECT_TRUE(reference.rgb == latest.rgb) << "the cancelled frame left a trace";
}

}  // namespace
}  // namespace nimbus
