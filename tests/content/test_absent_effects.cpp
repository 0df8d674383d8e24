// Simulate only what the scene calls for: a scene without terrain, fog,
// clouds or volume actors runs none of their systems, builds none of their
// tables and holds none of their memory; adding one effect builds only its
// own data.
#include <gtest/gtest.h>

#include "nimbus/content/phantoms.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/terrain/module.h"
#include "nimbus/clouds/module.h"
#include "nimbus/volumes/module.h"
#include "nimbus/media/transfer_function.h"
#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/volume_resources.h"
#include "test_support.h"

namespace nimbus {
namespace {

struct World {
  std::unique_ptr<Engine> engine;
  std::shared_ptr<TerrainResources> terrain;
  std::shared_ptr<CloudResources> clouds;
  std::shared_ptr<VolumeResources> volumes;
  FrameProfile frame() {
    Profiler profiler;
    profiler.beginFrame(0, 0.0);
    const FrameTime t{0, 0.0, 0.0};
    engine->update(t, profiler);
    engine->prepareView(t, 32, 18, profiler);
    FrameDescription f = engine->extract(t, 32, 18, profiler);
    FrameImage image;
    Renderer renderer;
    EXPECT_TRUE(renderer.render(f, image, profiler).ok());
    profiler.endFrame();
    return *profiler.lastFrame();
  }
};

World world(Registry r) {
  World w;
  w.engine = std::make_unique<Engine>(std::move(r));
  w.terrain = registerTerrainSystems(*w.engine);
  w.clouds = registerCloudsSystems(*w.engine);
  w.volumes = registerVolumesSystems(*w.engine);
  return w;
}

bool ran(const FrameProfile& f, const std::string& name) {
  const ProfileEntry* e = f.find(name);
  return e && e->ran;
}

bool anyEntryStartsWith(const FrameProfile& f, const std::string& prefix) {
  for (const ProfileEntry& e : f.entries)
    if (e.ran && e.name.rfind(prefix, 0) == 0) return true;
  for (const ProfileCounter& c : f.counters)
    if (c.name.rfind(prefix, 0) == 0) return true;
  return false;
}

TEST(AbsentEffects, AMeshAndFogBoxSceneRunsNoTerrainCloudOrVolumeWork) {
  World w = world(makeMediaTestScene(MediaTestCase::BoxInFrontOfMesh).registry);
  const FrameProfile f = w.frame();
  EXPECT_FALSE(ran(f, "update/cloudLighting"));
  EXPECT_FALSE(ran(f, "view/cloudLod"));
  EXPECT_FALSE(anyEntryStartsWith(f, "view/terrain"));
  EXPECT_FALSE(anyEntryStartsWith(f, "terrain/"));
  EXPECT_FALSE(anyEntryStartsWith(f, "fog/"));
  EXPECT_FALSE(anyEntryStartsWith(f, "clouds/"));
  EXPECT_FALSE(anyEntryStartsWith(f, "extract/cloud"));
  EXPECT_FALSE(anyEntryStartsWith(f, "render/media/volume"));
  EXPECT_TRUE(f.builds.size() <= 2u) << "only the mesh BVHs";
  for (const std::string& b : f.builds) EXPECT_NE(b.find("embree BVH"), std::string::npos) << b;
  EXPECT_EQ(w.terrain->terrains(), 0u);
  EXPECT_EQ(w.terrain->bytesHeld(), 0u);
  EXPECT_EQ(w.clouds->entryCount(), 0u);
  EXPECT_EQ(w.clouds->bytesHeld(), 0u);
  EXPECT_EQ(w.volumes->entryCount(), 0u);
  EXPECT_EQ(w.volumes->bytesHeld(), 0u);
}

TEST(AbsentEffects, ACloudSceneBuildsCloudDataButNoTerrainOrVolumeData) {
  World w = world(makeCloudTestScene(CloudTestCase::Outside).registry);
  const FrameProfile f = w.frame();
  EXPECT_TRUE(ran(f, "view/cloudLod"));
  EXPECT_FALSE(anyEntryStartsWith(f, "view/terrain"));
  EXPECT_FALSE(anyEntryStartsWith(f, "fog/"));
  EXPECT_EQ(w.terrain->terrains(), 0u);
  EXPECT_EQ(w.terrain->bytesHeld(), 0u);
  // The cloud's state and its 3D table; no 2D tables, gradients or bricks of volume actors.
  EXPECT_EQ(w.clouds->entryCount(), 2u);
  EXPECT_EQ(w.volumes->entryCount(), 0u);
  EXPECT_EQ(w.volumes->bytesHeld(), 0u);
  for (const std::string& b : f.builds) EXPECT_EQ(b.find("gradients"), std::string::npos) << b;
}

TEST(AbsentEffects, TerrainWithoutFogBuildsNoFogTable) {
  TerrainTestScene s = makeTerrainFlythroughScene(129, 20.0);
  s.registry.remove<GroundFog>(s.terrain);
  World w = world(std::move(s.registry));
  const FrameProfile f = w.frame();
  EXPECT_TRUE(ran(f, "view/terrainRefine"));
  EXPECT_FALSE(anyEntryStartsWith(f, "fog/"));
  for (const std::string& b : f.builds) EXPECT_EQ(b.find("ground-fog"), std::string::npos) << b;
  EXPECT_FALSE(ran(f, "view/cloudLod"));
  EXPECT_EQ(w.clouds->entryCount(), 0u);
  EXPECT_EQ(w.volumes->entryCount(), 0u);
  EXPECT_EQ(w.terrain->terrains(), 1u);
}

// Each volume-actor mode builds only what it reads: MIP no pre-integration
// table and no gradients; an isosurface gradients but no table; DVR a table
// but no gradients.
TEST(AbsentEffects, EachVolumeModeBuildsOnlyWhatItReads) {
  struct Case {
    VolumeRenderMode mode;
    bool table, gradients;
    bool voxelCopy;  // the kernels' look at the voxels (compact_voxels.h): only modes whose kernels read it
    Classification classification = Classification::PreintegratedExact;
  };
  for (const Case c : {Case{VolumeRenderMode::Mip, false, false, true}, Case{VolumeRenderMode::Isosurface, false, true, false},
                       Case{VolumeRenderMode::Dvr, true, false, true},
                       Case{VolumeRenderMode::Dvr, false, false, false, Classification::PostClassified}}) {
    Registry r;
    const Entity cam = r.create();
    r.emplace<Transform>(cam, Transform{vec3(0, 0, 2), quat(1, 0, 0, 0), vec3(1)});
    r.emplace<Camera>(cam);
    VolumeActor a;
    a.grid = makeSheppLogan(24);
    a.transferFunction = std::make_shared<TransferFunction>(transferFunctionPreset("ct-bone").value());
    a.mode = c.mode;
    a.classification = c.classification;
    if (c.mode == VolumeRenderMode::Isosurface) a.isosurfaces.push_back(Isosurface{0.5f, vec3(0.9f), 1.0f});
    r.emplace<VolumeActor>(r.create(), a);
    World w = world(std::move(r));
    const FrameProfile f = w.frame();
    bool table = false, gradients = false, voxelCopy = false;
    for (const std::string& b : f.builds) {
      table = table || b.find("pre-integration table") != std::string::npos;
      gradients = gradients || b.find("gradients") != std::string::npos;
      voxelCopy = voxelCopy || b.find("copy of the voxels") != std::string::npos;
    }
    EXPECT_EQ(table, c.table) << int(c.mode);
    EXPECT_EQ(gradients, c.gradients) << int(c.mode);
    EXPECT_EQ(voxelCopy, c.voxelCopy) << int(c.mode) << " classification " << int(c.classification);
    EXPECT_EQ(w.terrain->terrains(), 0u);
    EXPECT_FALSE(ran(f, "view/cloudLod"));
  }
}

}  // namespace
}  // namespace nimbus
