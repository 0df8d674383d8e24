// Plug-in point of the terrain subsystem: registers its scene-file components
// (terrain, groundFog) with the schema and its extractor with the engine.
// Front ends call both once per engine, after constructing it and before
// loading scenes. Height-field files and procedural terrain come from the
// content library through TerrainContent (dependency inversion, as for
// volumes).
#pragma once

#include <filesystem>
#include <functional>
#include <compare>
#include <map>
#include <string>
#include <memory>

#include "nimbus/engine/derived_cache.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"
#include "nimbus/terrain/fog_medium.h"
#include "nimbus/terrain/horizon_map.h"
#include "nimbus/terrain/terrain.h"

namespace nimbus {

struct ProceduralTerrainParams {
  int size = 2049;          // samples per side, 2^n + 1
  float spacing = 10.0f;    // metres
  float height = 1400.0f;   // metres from the lowest valley to the highest peak (about)
  uint32_t seed = 7;
};

struct HeightFileParams {
  // Metres between samples along x (columns, east) and z (rows, south);
  // 0 on an axis: 30 m, or for .hgt tiles 1 or 3 arc-seconds north-south
  // and that times cos(latitude) east-west, the latitude from the file name.
  vec2 spacing{0.0f};
  float heightScale = 1.0f;   // metres per stored unit (16-bit PNG / TIFF integers; .hgt is metres)
  float heightOffset = 0.0f;  // metres added
};

struct TerrainContent {
  std::function<Result<std::shared_ptr<HeightField>>(const ProceduralTerrainParams&)> procedural;
  std::function<Result<std::shared_ptr<HeightField>>(const std::filesystem::path&, const HeightFileParams&)> file;
};

void registerTerrainComponents(SceneSchema& schema, TerrainContent content);
// The terrain components without file or procedural sources (tests, tools).
void registerTerrainComponents(SceneSchema& schema);

// Per-terrain state between frames: the C-LOD, the Embree tiles kept while
// unchanged, the fog's table and projection storage. The view preparer
// ("view/terrain") refines, meshes and builds; the extractor only reads.
// Tests and benchmarks read it too.
class TerrainResources final : public EngineModule {
 public:
  explicit TerrainResources(TerrainContent content = {}) : content_(std::move(content)) {}
  ModuleReport report() const override;
  // terrain and groundFog, with the content's sources.
  void registerComponents(SceneSchema& schema) const override;
  // The view preparers (refinement, tiles, fog table) and the extractor.
  void install(Engine& engine) override;
  struct State {
    std::unique_ptr<TerrainLod> lod;
    std::map<uint32_t, std::pair<uint64_t, std::shared_ptr<const MeshAsset>>> tiles;  // node -> digest, mesh
    TerrainMesh mesh;
    // Two, used by alternate frames: a frame still rendering keeps its own
    // while the next one is prepared and extracted.
    std::shared_ptr<FogProjectionStorage> fogStorage[2] = {std::make_shared<FogProjectionStorage>(),
                                                            std::make_shared<FogProjectionStorage>()};
    std::shared_ptr<const PreintegrationTable3D> fogTable;
    uint64_t fogTableKey = 0;
    // The horizon towards the sun it was built for (TerrainShadows::Horizon).
    std::shared_ptr<const HorizonMap> horizon;
    bool horizonRefused = false;  // it would not fit the memory limit: rays instead (said once)
    // Counters of the last frame.
    size_t tilesRebuilt = 0, tilesKept = 0;
    double refineMs = 0.0, meshMs = 0.0, tilesMs = 0.0;
  };
  // The state of a terrain (and its fog, or nullptr), built on first use.
  State& state(const std::shared_ptr<const HeightField>& terrain, const GroundFog* fog, float minimumAccuracy,
               Profiler& profiler);
  // The state prepared for this terrain and fog, or nullptr; changes nothing.
  const State* prepared(const std::shared_ptr<const HeightField>& terrain, const GroundFog* fog) const;
  void beginFrame() { states_.beginFrame(); }
  size_t terrains() const { return states_.entryCount(); }
  // Memory held: C-LOD arrays, tile meshes, fog tables and buffers (the fog map too).
  size_t bytesHeld() const;

 private:
  // A terrain's state is keyed by its height field (identity) and what its
  // fog map is made of, compared exactly.
  struct Key {
    const HeightField* terrain = nullptr;
    bool fog = false;
    const HeightField* fogMap = nullptr;
    float mapScale = 0.0f, valleyLevel = 0.0f;
    auto operator<=>(const Key&) const = default;
  };
  static Key keyOf(const HeightField* terrain, const GroundFog* fog);
  DerivedCache<Key> states_;
  TerrainContent content_;
};

// Installs a new TerrainResources on the engine and returns it.
std::shared_ptr<TerrainResources> registerTerrainSystems(Engine& engine);

// Fog valleys: thickness = max(0, level - height), the default fog map.
std::shared_ptr<HeightField> fogFillingValleys(const HeightField& terrain, float level);

}  // namespace nimbus
