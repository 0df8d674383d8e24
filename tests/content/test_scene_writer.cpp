// The scene writer (scene_file.h): parse, write and parse again gives the
// same scene, checked where it matters, in the rendered picture, and by
// the written text being a fixed point; edits change a component in place,
// all or nothing; base scenes add, remove and edit entities.
#include <gtest/gtest.h>


#include "nimbus/clouds/cloud.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/volumes/volume_actor.h"
#include "test_support.h"

namespace nimbus {
namespace {

// Every component type of the full schema, with members off their defaults,
// sources from files (relative paths), phantoms and procedures.
const char* kEveryComponent = R"({"format": "nimbus-scene", "version": 1, "entities": [
  {"name": "camera", "transform": {"position": [0, 30, 160], "lookAt": [0, 10, 0]}, "camera": {"fov": 55, "near": 0.2, "far": 5000}},
  {"name": "sun", "sun": {"elevationDegrees": 35, "azimuthDegrees": 40, "color": [1, 0.9, 0.8], "intensity": 3, "angularDiameterDegrees": 1}},
  {"name": "sky", "sky": {"zenithColor": [0.1, 0.3, 0.7], "intensity": 0.9, "sunGlow": 0.4}},
  {"name": "ground", "transform": {"position": [0, -4, 0]},
   "terrain": {"source": {"procedural": {"size": 65, "spacing": 6, "height": 30, "seed": 3}}, "pixelError": 3, "shadows": "rays",
               "material": {"snowLine": 0.6}},
   "groundFog": {"source": {"valleys": {"level": 8}}, "extinction": 0.02, "profile": "constant"}},
  {"name": "ball", "transform": {"position": [-30, 15, 20], "scale": 8},
   "mesh": {"primitive": "sphere", "segments": 24, "color": [0.9, 0.2, 0.1], "checker": {"cells": 4}}},
  {"name": "box", "transform": {"position": [30, 12, 30], "eulerDegrees": [0, 30, 10], "scale": 6}, "mesh": {"gltf": "assets/Box.gltf"}},
  {"name": "smoke", "transform": {"position": [0, 18, 40], "scale": [10, 6, 10]}, "homogeneousMedium": {"sigmaT": 0.15, "emission": [0.1, 0.1, 0.12]}},
  {"name": "torus", "transform": {"position": [20, 20, 60], "scale": 0.6},
   "volumeActor": {"volume": "phantom:torus:24", "transferFunction": {"preset": "ct-bone"}, "mode": "mixed",
                   "isosurfaces": [{"value": 0.5, "color": [0.2, 0.8, 0.3], "opacity": 0.6}], "shading": true,
                   "cuttingPlanes": [{"normal": [0, 0, 1], "offset": 0.01}], "step": 0.7}},
  {"name": "head", "transform": {"position": [-20, 22, 70], "scale": 0.5},
   "volumeActor": {"volume": "data/phantom.nrrd", "mode": "dvr", "classification": "preintegrated-fast", "tableResolution": 64}},
  {"name": "cloud", "transform": {"position": [0, 60, -40]},
   "cloud": {"source": {"procedural": {"dims": [25, 13, 25], "cellSize": 8, "seed": 5}}, "extinction": 0.05, "ambient": 0.4}},
  {"name": "flyer", "cameraPath": {"keyframes": [{"time": 0, "position": [0, 5, 0], "lookAt": [1, 5, 0]},
                                                {"time": 4, "position": [10, 5, 0], "rotation": [0, 0.7071068, 0, 0.7071068]}],
                                   "clampAboveTerrain": 2}}
]})";

std::filesystem::path writeSceneFiles(const std::string& name) {
  const auto dir = test::outputDir(name);
  std::filesystem::create_directories(dir / "assets");
  std::filesystem::create_directories(dir / "data");
  std::filesystem::copy_file(test::assetPath("Box.gltf"), dir / "assets/Box.gltf",
                             std::filesystem::copy_options::overwrite_existing);
  EXPECT_TRUE(writeNrrd(*makeSheppLogan(20), dir / "data/phantom.nrrd", true, VoxelType::UInt8).ok());
  test::writeFile(dir / "scene.json", kEveryComponent);
  return dir;
}

FrameImage render(Registry registry) {
  std::unique_ptr<Engine> engine = createEngine(std::move(registry));
  return test::renderFrame(*engine, 96, 64, 0.0);
}

TEST(SceneWriter, ParseWriteParseGivesTheSamePicture) {
  const auto dir = writeSceneFiles("scene_writer");
  Result<Registry> first = loadScene(dir / "scene.json", fullSceneSchema());
  ASSERT_TRUE(first.ok()) << first.error().format();
  // Written into another folder: the relative paths follow.
  const auto out = dir / "saved";
  std::filesystem::create_directories(out);
  Result<std::string> text = writeScene(*first, fullSceneSchema(), out);
  ASSERT_TRUE(text.ok()) << text.error().format();
  test::writeFile(out / "scene.json", *text);
  EXPECT_NE(text->find("\"../assets/Box.gltf\""), std::string::npos) << *text;
  EXPECT_NE(text->find("\"../data/phantom.nrrd\""), std::string::npos);
  EXPECT_NE(text->find("\"phantom:torus:24\""), std::string::npos);

  Result<Registry> second = loadScene(out / "scene.json", fullSceneSchema());
  ASSERT_TRUE(second.ok()) << second.error().format();
  EXPECT_EQ(second->entities().size(), first->entities().size());
  // A fixed point: writing the reloaded scene gives the same text.
  Result<std::string> again = writeScene(*second, fullSceneSchema(), out);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *text);

  const FrameImage a = render(std::move(*first));
  const FrameImage b = render(std::move(*second));
  ASSERT_EQ(a.color.size(), b.color.size());
  EXPECT_TRUE(a.color == b.color) << "the reloaded scene renders differently";

  // Positive control: the comparison sees a single member's change.
  std::string changed = *text;
  const std::string from = "\"sigmaT\": 0.15";
  ASSERT_NE(changed.find(from), std::string::npos);
  changed.replace(changed.find(from), from.size(), "\"sigmaT\": 0.3");
  Result<Registry> third = parseScene(changed, "changed.json", out, fullSceneSchema());
  ASSERT_TRUE(third.ok()) << third.error().format();
  const FrameImage c = render(std::move(*third));
  EXPECT_FALSE(a.color == c.color);
}

TEST(SceneWriter, WritesEveryMemberOfEveryComponent) {
  const auto dir = writeSceneFiles("scene_writer_members");
  Result<Registry> reg = loadScene(dir / "scene.json", fullSceneSchema());
  ASSERT_TRUE(reg.ok()) << reg.error().format();
  // Every component type of the schema is in the scene, and each writes its
  // members (a component the writer forgot would be missing from the text).
  std::set<std::string> written;
  for (Entity e : reg->entities()) {
    Result<nlohmann::ordered_json> entity = writeEntity(*reg, e, fullSceneSchema(), dir);
    ASSERT_TRUE(entity.ok()) << entity.error().format();
    for (auto it = entity->begin(); it != entity->end(); ++it) written.insert(it.key());
  }
  for (const std::string& key : fullSceneSchema().keys()) EXPECT_TRUE(written.count(key)) << key;
  // Members the file left at their defaults are written too (the defaults
  // may change; the saved scene must not).
  const Entity cloud = reg->entities()[9];
  Result<nlohmann::ordered_json> c = writeEntity(*reg, cloud, fullSceneSchema(), dir);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ((*c)["cloud"]["tableLengths"], 128);
  EXPECT_EQ((*c)["cloud"]["lighting"], "single-scattering");
  EXPECT_TRUE((*c)["cloud"].contains("source"));
}

TEST(SceneWriter, ComponentsMadeInCodeAreNamedNotWrittenWrong) {
  Result<Registry> builtin = fullSceneSchema().baseResolver()("builtin:volume-head");
  ASSERT_TRUE(builtin.ok());
  Result<std::string> text = writeScene(*builtin, fullSceneSchema(), ".");
  ASSERT_FALSE(text.ok());
  EXPECT_NE(text.error().format().find("volumeActor was made in code"), std::string::npos) << text.error().format();
}

TEST(SceneWriter, EditsChangeOnlyTheMembersGivenAndFailWhole) {
  const auto dir = writeSceneFiles("scene_writer_edits");
  Result<Registry> reg = loadScene(dir / "scene.json", fullSceneSchema());
  ASSERT_TRUE(reg.ok());
  const Entity head = reg->entities()[8];
  const VolumeActor before = reg->get<VolumeActor>(head);
  ASSERT_TRUE(applyComponentEdit(*reg, head, fullSceneSchema(), "volumeActor", {{"step", 0.25}}, dir).ok());
  const VolumeActor& after = reg->get<VolumeActor>(head);
  EXPECT_EQ(after.stepVoxels, 0.25f);
  EXPECT_EQ(after.grid, before.grid);  // the volume is kept, not reloaded
  EXPECT_EQ(after.transferFunction, before.transferFunction);
  EXPECT_EQ(after.tableResolution, 64);
  EXPECT_EQ(after.classification, Classification::PreintegratedFast);
  // The source survives the edit: the entity still writes whole.
  Result<nlohmann::ordered_json> written = writeEntity(*reg, head, fullSceneSchema(), dir);
  ASSERT_TRUE(written.ok()) << written.error().format();
  EXPECT_EQ((*written)["volumeActor"]["volume"], "data/phantom.nrrd");

  // A bad member: reported with its pointer, and nothing changes (not even
  // the good member given with it).
  Status bad = applyComponentEdit(*reg, head, fullSceneSchema(), "volumeActor", {{"step", 4.0}, {"tableResolution", 1}},
                                  dir, "inspector");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().format().find("/volumeActor/tableResolution"), std::string::npos) << bad.error().format();
  EXPECT_EQ(reg->get<VolumeActor>(head).stepVoxels, 0.25f);

  // A cloud's knob: its field is kept.
  const Entity cloud = reg->entities()[9];
  const auto field = reg->get<Cloud>(cloud).field;
  ASSERT_TRUE(applyComponentEdit(*reg, cloud, fullSceneSchema(), "cloud", {{"render", "ray"}}, dir).ok());
  EXPECT_EQ(reg->get<Cloud>(cloud).field, field);
  EXPECT_EQ(reg->get<Cloud>(cloud).render, CloudRenderMode::RayCast);
  EXPECT_EQ(reg->get<Cloud>(cloud).extinction, 0.05f);

  // null removes; the example adds a complete component.
  ASSERT_TRUE(applyComponentEdit(*reg, cloud, fullSceneSchema(), "cloud", nullptr, dir).ok());
  EXPECT_FALSE(reg->has<Cloud>(cloud));
  for (const std::string& key : fullSceneSchema().keys()) {
    const Entity e = reg->create();
    const Status added = applyComponentEdit(*reg, e, fullSceneSchema(), key, fullSceneSchema().component(key)->example, dir);
    EXPECT_TRUE(added.ok()) << key << ": " << added.error().format();
    EXPECT_TRUE(fullSceneSchema().component(key)->write(*reg, e).has_value()) << key;
  }
}

TEST(SceneWriter, BaseScenesAddRemoveAndEditEntities) {
  Result<Registry> base = fullSceneSchema().baseResolver()("builtin:volume-head");
  ASSERT_TRUE(base.ok());
  const size_t n = base->entities().size();
  ASSERT_GE(n, 3u);
  int camera = -1, actor = -1;
  for (size_t i = 0; i < n; ++i) {
    if (base->has<Camera>(base->entities()[i])) camera = int(i);
    if (base->has<VolumeActor>(base->entities()[i])) actor = int(i);
  }
  ASSERT_GE(camera, 0);
  ASSERT_GE(actor, 0);
  const std::string text = R"({"format": "nimbus-scene", "version": 1, "base": "builtin:volume-head",
    "edits": [{"entity": )" + std::to_string(actor) + R"(, "volumeActor": {"step": 0.5}, "homogeneousMedium": {"sigmaT": 0.2}},
              {"entity": )" + std::to_string(camera) + R"(, "camera": {"fov": 30}}],
    "entities": [{"name": "new box", "transform": {"position": [1, 2, 3]}, "mesh": {"primitive": "box"}}]})";
  Result<Registry> edited = parseScene(text, "based.json", ".", fullSceneSchema());
  ASSERT_TRUE(edited.ok()) << edited.error().format();
  EXPECT_EQ(edited->entities().size(), n + 1);
  const Entity a = edited->entities()[size_t(actor)];
  EXPECT_EQ(edited->get<VolumeActor>(a).stepVoxels, 0.5f);
  EXPECT_EQ(edited->get<HomogeneousMedium>(a).sigmaT, 0.2f);  // a component added to a base entity
  EXPECT_EQ(edited->get<Camera>(edited->entities()[size_t(camera)]).verticalFovDegrees, 30.0f);
  EXPECT_EQ(edited->get<Name>(edited->entities()[n]).value, "new box");

  // Removing: a component by null, an entity by "remove".
  const std::string removing = R"({"base": "builtin:volume-head", "edits": [
    {"entity": )" + std::to_string(actor) + R"(, "volumeActor": null}, {"entity": )" + std::to_string(camera) + R"(, "remove": true}]})";
  Result<Registry> removed = parseScene(removing, "removed.json", ".", fullSceneSchema());
  ASSERT_TRUE(removed.ok()) << removed.error().format();
  EXPECT_EQ(removed->count<VolumeActor>(), 0u);
  EXPECT_EQ(removed->entities().size(), n - 1);
  // null is an edit's word only: a scene's own entity must give an object.
  Result<Registry> nullInFile =
      parseScene(R"({"entities": [{"name": "x", "mesh": null}]})", "null.json", ".", fullSceneSchema());
  ASSERT_FALSE(nullInFile.ok());
  EXPECT_NE(nullInFile.error().format().find("/entities/0/mesh"), std::string::npos);
}

}  // namespace
}  // namespace nimbus
