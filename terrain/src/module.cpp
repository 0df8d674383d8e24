#include "nimbus/terrain/module.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <sstream>

#include <nlohmann/json.hpp>

#include "nimbus/engine/components.h"
#include "nimbus/engine/log.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/media/transfer_function.h"

namespace nimbus {

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

vec3 readColor(JsonObjectReader& r, const std::string& key, const vec3& fallback) { return r.nonNegativeVec3(key, fallback); }

const std::vector<std::pair<std::string, FogProfile>> kProfileNames = {{"linear", FogProfile::Linear},
                                                                          {"constant", FogProfile::Constant}};
const std::vector<std::pair<std::string, TerrainShadows>> kShadowNames = {{"rays", TerrainShadows::Rays},
                                                                         {"horizon", TerrainShadows::Horizon}};
const std::vector<std::pair<std::string, FogRender>> kFogRenderNames = {
    {"projected", FogRender::Projected}, {"emissive", FogRender::Emissive}, {"exact", FogRender::Exact}};

void parseTerrain(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx, const TerrainContent& content) {
  Terrain t = ctx.start<Terrain>(reg, e);
  const size_t before = r.diagnostics().count();
  if (!r.has("source") && !t.field) r.error("", "missing key 'source' ({\"procedural\": {...}} or {\"file\": path})");
  if (auto src = r.object("source")) {
    if (src->has("procedural") == src->has("file")) {
      src->error("", "give exactly one of 'procedural' and 'file'");
    } else if (src->has("procedural")) {
      ProceduralTerrainParams p;
      if (auto pr = src->object("procedural")) {
        p.size = int(pr->integer("size", p.size, 3, 8193));
        if (!isPowerOfTwoPlusOne(p.size)) pr->error("size", "must be 2^n + 1 (for example 1025, 2049)");
        p.spacing = float(pr->numberInRange("spacing", p.spacing, 0.0, 1e5, true));
        p.height = float(pr->numberInRange("height", p.height, 0.0, 1e5));
        p.seed = uint32_t(pr->integer("seed", p.seed, 0, 1000000000));
        pr->finish();
      }
      if (r.diagnostics().count() == before) {
        if (!content.procedural) {
          src->error("procedural", "procedural terrain is not available in this program");
        } else if (auto f = content.procedural(p); !f) {
          for (const Diagnostic& d : f.error().diagnostics()) src->error("procedural", d.message);
        } else {
          t.field = *f;
        }
      }
    } else {
      const std::optional<std::string> file = src->string("file");
      HeightFileParams p;
      // "spacing": one number for both axes, or [x, z].
      if (const nlohmann::json* sp = src->raw("spacing")) {
        auto valid = [](const nlohmann::json& v) { return v.is_number() && v.get<double>() > 0.0 && v.get<double>() <= 1e5; };
        if (valid(*sp)) p.spacing = vec2(float(sp->get<double>()));
        else if (sp->is_array() && sp->size() == 2 && valid((*sp)[0]) && valid((*sp)[1]))
          p.spacing = vec2(float((*sp)[0].get<double>()), float((*sp)[1].get<double>()));
        else src->error("spacing", "expected metres between samples in (0, 1e5]: a number, or [x, z]");
      }
      p.heightScale = float(src->number("heightScale", p.heightScale));
      p.heightOffset = float(src->number("heightOffset", p.heightOffset));
      if (file && r.diagnostics().count() == before) {
        if (!content.file) {
          src->error("file", "height-field files are not available in this program");
        } else if (auto f = content.file(ctx.resolve(*file), p); !f) {
          for (const Diagnostic& d : f.error().diagnostics()) src->error("file", d.format());
        } else {
          t.field = *f;
        }
      }
    }
    src->finish();
  }
  t.pixelError = float(r.numberInRange("pixelError", t.pixelError, 0.0, 1e4, true));
  t.lod.minimumAccuracy = float(r.numberInRange("minimumAccuracy", t.lod.minimumAccuracy, 2.0, 1e4));
  t.lod.morphing = r.boolean("morphing", t.lod.morphing);
  t.lod.frustumCulling = r.boolean("frustumCulling", t.lod.frustumCulling);
  t.tileSize = int(r.integer("tileSize", t.tileSize, 2, 4096));
  t.shadows = readChoice(r, "shadows", t.shadows, kShadowNames);
  if ((t.tileSize & (t.tileSize - 1)) != 0) r.error("tileSize", "must be a power of two");
  if (auto m = r.object("material")) {
    t.material.grass = readColor(*m, "grass", t.material.grass);
    t.material.dryGrass = readColor(*m, "dryGrass", t.material.dryGrass);
    t.material.rock = readColor(*m, "rock", t.material.rock);
    t.material.snow = readColor(*m, "snow", t.material.snow);
    t.material.snowLine = float(m->numberInRange("snowLine", t.material.snowLine, 0.0, 2.0));
    t.material.rockSlope = float(m->numberInRange("rockSlope", t.material.rockSlope, 0.0, 1.0));
    m->finish();
  }
  r.finish();
  if (r.diagnostics().count() == before && t.field) reg.emplace<Terrain>(e, std::move(t));
}

void parseGroundFog(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx,
                    const TerrainContent& content) {
  GroundFog f = ctx.start<GroundFog>(reg, e);
  const bool isNew = !(ctx.editing && reg.tryGet<GroundFog>(e));
  const size_t before = r.diagnostics().count();
  if (r.has("source")) {
    f.map.reset();  // a new source replaces the old one
    f.valleyLevel = 0.0f;
    f.mapScale = 1.0f;
  }
  if (!r.has("source") && !isNew) {
  } else if (auto src = r.object("source")) {
    if (src->has("valleys") == src->has("file")) {
      src->error("", "give exactly one of 'valleys' and 'file'");
    } else if (src->has("valleys")) {
      if (auto v = src->object("valleys")) {
        f.valleyLevel = float(v->number("level", 0.0));
        v->finish();
      }
    } else {
      const std::optional<std::string> file = src->string("file");
      HeightFileParams p;
      f.mapScale = float(src->numberInRange("scale", f.mapScale, 0.0, 1e6));
      if (file && r.diagnostics().count() == before) {
        if (!content.file) {
          src->error("file", "fog-map files are not available in this program");
        } else if (auto m = content.file(ctx.resolve(*file), p); !m) {
          for (const Diagnostic& d : m.error().diagnostics()) src->error("file", d.format());
        } else {
          f.map = *m;
        }
      }
    }
    src->finish();
  } else {
    r.error("", "missing key 'source' ({\"valleys\": {\"level\": metres}} or {\"file\": path})");
  }
  f.extinction = float(r.numberInRange("extinction", f.extinction, 0.0, 10.0));
  f.bottomColor = r.nonNegativeVec3("bottomColor", f.bottomColor);
  f.topColor = r.nonNegativeVec3("topColor", f.topColor);
  f.profile = readChoice(r, "profile", f.profile, kProfileNames);
  f.render = readChoice(r, "render", f.render, kFogRenderNames);
  f.tableValues = int(r.integer("tableValues", f.tableValues, 2, 1024));
  f.tableLengths = int(r.integer("tableLengths", f.tableLengths, 2, 4096));
  // The 3D table: tableValues^2 x tableLengths samples.
  if (Status fits = checkMemory({uint64_t(f.tableValues), uint64_t(f.tableValues), uint64_t(f.tableLengths),
                                 sizeof(PreintegratedSample)},
                                "a pre-integration table of " + std::to_string(f.tableValues) + "x" +
                                    std::to_string(f.tableValues) + "x" + std::to_string(f.tableLengths));
      !fits)
    r.error("tableValues", fits.error().diagnostics().front().message);
  f.terminationTransmittance = float(r.numberInRange("earlyTermination", f.terminationTransmittance, 0.0, 1.0, false, true));
  f.resolution = readChoice(r, "resolution", f.resolution, projectionResolutionNames());
  r.finish();
  if (r.diagnostics().count() == before) reg.emplace<GroundFog>(e, std::move(f));
}

using ojson = nlohmann::ordered_json;
ojson v3(const vec3& v) { return ojson::array({v.x, v.y, v.z}); }

// Every member but the source (the height field's procedure or file).
ComponentMembers writeTerrain(const Terrain& t) {
  const TerrainMaterial& m = t.material;
  return {ojson{{"pixelError", t.pixelError},
                {"minimumAccuracy", t.lod.minimumAccuracy},
                {"morphing", t.lod.morphing},
                {"frustumCulling", t.lod.frustumCulling},
                {"tileSize", t.tileSize},
                {"shadows", choiceName(t.shadows, kShadowNames)},
                {"material", ojson{{"grass", v3(m.grass)},
                                   {"dryGrass", v3(m.dryGrass)},
                                   {"rock", v3(m.rock)},
                                   {"snow", v3(m.snow)},
                                   {"snowLine", m.snowLine},
                                   {"rockSlope", m.rockSlope}}}},
          true};
}

// Every member; the source too when it is the valleys' level (a fog map is a file).
ComponentMembers writeGroundFog(const GroundFog& f) {
  ComponentMembers out;
  if (f.map)
    out.needsSource = true;
  else
    out.json["source"] = ojson{{"valleys", {{"level", f.valleyLevel}}}};
  out.json["extinction"] = f.extinction;
  out.json["bottomColor"] = v3(f.bottomColor);
  out.json["topColor"] = v3(f.topColor);
  out.json["profile"] = choiceName(f.profile, kProfileNames);
  out.json["render"] = choiceName(f.render, kFogRenderNames);
  out.json["tableValues"] = f.tableValues;
  out.json["tableLengths"] = f.tableLengths;
  out.json["earlyTermination"] = f.terminationTransmittance;
  out.json["resolution"] = choiceName(f.resolution, projectionResolutionNames());
  return out;
}

// A terrain's horizon map placed in the world, for the surface pass.
class TerrainSunHorizon final : public SunHorizon {
 public:
  TerrainSunHorizon(std::shared_ptr<const HorizonMap> map, const vec3& offset) : map_(std::move(map)), offset_(offset) {}
  bool sunVisible(const vec3& p) const override { return map_->sunVisible(p.x - offset_.x, p.z - offset_.z); }
  vec3 directionToSun() const override { return map_->directionToSun(); }

 private:
  std::shared_ptr<const HorizonMap> map_;
  vec3 offset_;
};

// Where the terrain's local frame sits in the world: centred on the Transform position.
vec3 terrainOffset(const Registry& reg, Entity e, const HeightField& field) {
  const Transform* t = reg.tryGet<Transform>(e);
  const vec3 p = t ? t->position : vec3(0.0f);
  return p - vec3(0.5f * field.extent().x, 0.0f, 0.5f * field.extent().y);
}

std::shared_ptr<const MeshAsset> tileAsset(const TerrainTile& tile, const HeightField& field, const TerrainMaterial& m) {
  auto asset = std::make_shared<MeshAsset>();
  asset->name = "terrain tile";
  asset->source = "terrain";
  asset->dynamic = true;
  TriangleMesh mesh;
  mesh.name = "terrain tile " + std::to_string(tile.node);
  mesh.positions = tile.positions;
  mesh.indices = tile.indices;
  mesh.normals.reserve(tile.samples.size());
  mesh.colors.reserve(tile.samples.size());
  const float range = std::max(1e-3f, field.maxHeight() - field.minHeight());
  const int n = field.size();
  for (uint32_t s : tile.samples) {
    const int i = int(s % uint32_t(n)), j = int(s / uint32_t(n));
    const vec3 nn = field.normal(i, j);
    mesh.normals.push_back(nn);
    mesh.colors.push_back(vec4(terrainAlbedo(m, (field.at(i, j) - field.minHeight()) / range, nn.y), 1.0f));
  }
  asset->meshes.push_back(std::move(mesh));
  asset->instances.push_back(MeshInstance{0, mat4(1.0f)});
  return asset;
}

uint64_t hashFloats(std::initializer_list<float> values) {
  uint64_t h = 1469598103934665603ull;
  for (float v : values) {
    uint32_t u;
    std::memcpy(&u, &v, 4);
    h = (h ^ u) * 1099511628211ull;
  }
  return h;
}

}  // namespace

vec3 terrainAlbedo(const TerrainMaterial& m, float heightFraction, float normalY) {
  const float slope = std::clamp((1.0f - normalY) * 4.0f, 0.0f, 1.0f);  // 0 flat .. 1 at about 41 degrees
  const vec3 grass = glm::mix(m.grass, m.dryGrass, std::clamp(heightFraction * 1.6f, 0.0f, 1.0f));
  vec3 c = glm::mix(grass, m.rock, glm::smoothstep(m.rockSlope - 0.15f, m.rockSlope + 0.15f, slope));
  const float snow = glm::smoothstep(m.snowLine - 0.05f, m.snowLine + 0.05f, heightFraction) *
                     (1.0f - glm::smoothstep(0.55f, 0.8f, slope));
  return glm::mix(c, m.snow, snow);
}

std::vector<vec4> terrainFrustumPlanes(const CameraView& cam, const vec3& offset) {
  std::vector<vec4> planes;
  const vec3 eye = cam.position - offset, fwd = cam.forward();
  const vec3 corners[4] = {cam.ray(0.0f, 0.0f).direction, cam.ray(float(cam.width), 0.0f).direction,
                           cam.ray(float(cam.width), float(cam.height)).direction,
                           cam.ray(0.0f, float(cam.height)).direction};
  planes.push_back(vec4(fwd, glm::dot(fwd, eye)));
  for (int i = 0; i < 4; ++i) {
    vec3 n = glm::cross(corners[i], corners[(i + 1) % 4]);
    if (glm::dot(n, fwd) < 0.0f) n = -n;
    planes.push_back(vec4(n, glm::dot(n, eye)));
  }
  return planes;
}

float pixelAccuracy(float pixelError, float minimumAccuracy, int imageHeight, float verticalFovRadians) {
  const float focal = 0.5f * float(imageHeight) / std::tan(0.5f * verticalFovRadians);
  const float C = std::max(2.0f, minimumAccuracy);
  return focal / (pixelError * (C - 0.5f * std::sqrt(2.0f)));
}

std::optional<float> terrainSurfaceHeight(const HeightField& field, const vec3& centre, float x, float z) {
  const float gi = (x - centre.x) / field.spacing().x + 0.5f * float(field.size() - 1);
  const float gj = (z - centre.z) / field.spacing().y + 0.5f * float(field.size() - 1);
  const float last = float(field.size() - 1);
  if (!(gi >= 0.0f && gi <= last && gj >= 0.0f && gj <= last)) return std::nullopt;
  return centre.y + field.sample(gi, gj);
}

std::shared_ptr<HeightField> fogFillingValleys(const HeightField& terrain, float level) {
  std::vector<float> t(terrain.heights().size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = std::max(0.0f, level - terrain.heights()[i]);
  return std::make_shared<HeightField>(terrain.size(), terrain.spacing(), std::move(t), "fog: valleys");
}

std::shared_ptr<HeightField> fogThickness(const HeightField& terrain, const GroundFog& fog) {
  if (!fog.map) return fogFillingValleys(terrain, fog.valleyLevel);
  const HeightField& m = *fog.map;
  const int n = terrain.size();
  std::vector<float> t(size_t(n) * size_t(n));
  const float s = float(m.size() - 1) / float(n - 1);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) t[size_t(j) * size_t(n) + size_t(i)] = std::max(0.0f, fog.mapScale * m.sample(float(i) * s, float(j) * s));
  return std::make_shared<HeightField>(n, terrain.spacing(), std::move(t), "fog: " + m.source());
}

TerrainResources::State& TerrainResources::state(const std::shared_ptr<const HeightField>& terrain,
                                                 const GroundFog* fog, float minimumAccuracy, Profiler& profiler) {
  const Key key = keyOf(terrain.get(), fog);
  std::shared_ptr<State> found = states_.find<State>(key, terrain);
  if (!found) found = states_.store(key, std::make_shared<State>(), terrain, 0);
  State& s = *found;
  if (!s.lod) {
    const auto start = Clock::now();
    std::shared_ptr<const HeightField> thickness = fog ? fogThickness(*terrain, *fog) : nullptr;
    s.lod = std::make_unique<TerrainLod>(terrain, thickness, minimumAccuracy);
    profiler.built("terrain C-LOD roughness of " + std::to_string(terrain->size()) + "^2 samples" +
                   (fog ? " with its fog map" : "") + " (" + std::to_string(msSince(start)) + " ms): first use");
  }
  return s;
}

TerrainResources::Key TerrainResources::keyOf(const HeightField* terrain, const GroundFog* fog) {
  Key key;
  key.terrain = terrain;
  if (fog) key = Key{terrain, true, fog->map.get(), fog->mapScale, fog->valleyLevel};
  return key;
}

const TerrainResources::State* TerrainResources::prepared(const std::shared_ptr<const HeightField>& terrain,
                                                          const GroundFog* fog) const {
  const std::shared_ptr<const State> s = states_.peek<State>(keyOf(terrain.get(), fog));
  return s && s->lod ? s.get() : nullptr;
}

ModuleReport TerrainResources::report() const {
  return ModuleReport{"terrain", bytesHeld(), std::to_string(terrains()) + " terrain state" + (terrains() == 1 ? "" : "s") +
                                                 " (C-LOD, Embree tiles, horizon maps, fog table and buffers)"};
}

size_t TerrainResources::bytesHeld() const {
  size_t n = 0;
  states_.forEach<State>([&](const Key&, const State& s, size_t) {
    if (s.lod) n += s.lod->bytes() + (s.lod->fog() ? s.lod->fog()->heights().capacity() * sizeof(float) : 0);
    for (const auto& [node, tile] : s.tiles)
      for (const TriangleMesh& m : tile.second->meshes)
        n += m.positions.capacity() * sizeof(vec3) * 2 + m.colors.capacity() * sizeof(vec4) + m.indices.capacity() * 4;
    if (s.fogTable) n += s.fogTable->bytes();
    if (s.horizon) n += s.horizon->bytes();
    for (const auto& storage : s.fogStorage)
      n += storage->buffer.color.capacity() * sizeof(vec3) + storage->buffer.opticalDepth.capacity() * 4 * 4 +
           storage->tetrahedra.capacity() * sizeof(Tetrahedron);
  });
  return n;
}

void registerTerrainComponents(SceneSchema& schema, TerrainContent content) {
  schema.add<Terrain>("terrain",
             "height field: source ({procedural: {size, spacing, height, seed}} | {file, spacing, heightScale, "
             "heightOffset}), pixelError, minimumAccuracy, morphing, frustumCulling, tileSize, material",
             [content](JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
               parseTerrain(r, reg, e, ctx, content);
             },
             writeTerrain, ojson{{"source", {{"procedural", {{"size", 513}, {"spacing", 10}, {"height", 600}, {"seed", 1}}}}}});
  schema.add<GroundFog>("groundFog",
             "fog layer on the entity's terrain: source ({valleys: {level}} | {file, scale}), extinction, "
             "bottomColor, topColor, profile (linear, constant), render (projected, emissive, exact), tableValues, "
             "tableLengths, earlyTermination, resolution (full, half, quarter)",
             [content](JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
               parseGroundFog(r, reg, e, ctx, content);
             },
             writeGroundFog, ojson{{"source", {{"valleys", {{"level", 120}}}}}});
}

void registerTerrainComponents(SceneSchema& schema) { registerTerrainComponents(schema, TerrainContent{}); }

void TerrainResources::registerComponents(SceneSchema& schema) const { registerTerrainComponents(schema, content_); }

std::shared_ptr<TerrainResources> registerTerrainSystems(Engine& engine) {
  auto resources = std::make_shared<TerrainResources>();
  engine.install(resources);
  return resources;
}

void TerrainResources::install(Engine& engine) {
  auto resources = std::static_pointer_cast<TerrainResources>(shared_from_this());
  // Every frame: drop the state of terrains gone.
  engine.addViewPreparer("unusedTerrainStates", [resources](const Registry&, const FrameDescription&, Profiler&) {
    resources->beginFrame();
  });
  // The view: refinement, meshing, tiles (kept while unchanged) and the fog's
  // table, for the frame's camera.
  engine.addViewPreparer<Terrain>("terrain", [resources](const Registry& registry, const FrameDescription& view,
                                                          Profiler& profiler) {
    if (!view.hasCamera) return;
    registry.view<Terrain>().each([&](Entity e, const Terrain& terrain) {
      if (!terrain.field) return;
      const GroundFog* fog = registry.tryGet<GroundFog>(e);
      TerrainResources::State& s = resources->state(terrain.field, fog, terrain.lod.minimumAccuracy, profiler);
      const HeightField& field = *terrain.field;
      const vec3 offset = terrainOffset(registry, e, field);
      const CameraView& cam = view.camera;
      const vec3 eye = cam.position - offset;

      auto t0 = Clock::now();
      TerrainLodParams params = terrain.lod;
      params.accuracy = pixelAccuracy(terrain.pixelError, params.minimumAccuracy, cam.height, cam.verticalFovRadians);
      TerrainCulling culling;
      culling.planes = terrainFrustumPlanes(cam, offset);
      culling.towardsSun = view.sun.present ? view.sun.directionToSun : vec3(0.0f, -1.0f, 0.0f);
      s.lod->update(eye, params, &culling);
      s.refineMs = msSince(t0);

      t0 = Clock::now();
      s.lod->mesh(eye, std::max(1, terrain.tileSize / 2), fog != nullptr, s.mesh);
      s.meshMs = msSince(t0);

      // Tiles: keep the meshes (and so their BVHs) of unchanged tiles.
      t0 = Clock::now();
      s.tilesRebuilt = s.tilesKept = 0;
      std::vector<std::shared_ptr<const MeshAsset>> assets(s.mesh.tiles.size());
      std::vector<int> rebuild;
      for (size_t k = 0; k < s.mesh.tiles.size(); ++k) {
        const TerrainTile& tile = s.mesh.tiles[k];
        auto it = s.tiles.find(tile.node);
        if (it != s.tiles.end() && it->second.first == tile.digest) {
          assets[k] = it->second.second;
          ++s.tilesKept;
        } else {
          rebuild.push_back(int(k));
        }
      }
      // Re-emitted tiles' meshes (normals and colours per vertex), one tile a task.
      parallelFor(0, int(rebuild.size()), 1, [&](IndexRange r) {
        for (int i = r.begin(); i != r.end(); ++i) {
          const size_t k = size_t(rebuild[size_t(i)]);
          assets[k] = tileAsset(s.mesh.tiles[k], field, terrain.material);
        }
      });
      s.tilesRebuilt = rebuild.size();
      std::map<uint32_t, std::pair<uint64_t, std::shared_ptr<const MeshAsset>>> next;
      for (size_t k = 0; k < s.mesh.tiles.size(); ++k) next[s.mesh.tiles[k].node] = {s.mesh.tiles[k].digest, assets[k]};
      s.tiles = std::move(next);
      s.tilesMs = msSince(t0);
      profiler.record("view/terrainRefine", s.refineMs);
      profiler.record("view/terrainMesh", s.meshMs);
      profiler.record("view/terrainTiles", s.tilesMs);

      // The horizon towards this frame's sun (the same map whatever the
      // frames before: it depends on the field and the sun only). A map over
      // the memory limit is refused once, with a warning: rays then.
      if (terrain.shadows == TerrainShadows::Horizon && view.sun.present && !s.horizonRefused &&
          (!s.horizon || s.horizon->directionToSun() != view.sun.directionToSun)) {
        const glm::ivec2 size = HorizonMap::gridSizeFor(field, view.sun.directionToSun);
        if (Status fits = checkMemory({uint64_t(size.x), uint64_t(size.y), sizeof(float)}, "the terrain's horizon map");
            !fits) {
          logWarning(fits.error().diagnostics().front().message + "; the terrain's shadows use rays instead");
          s.horizonRefused = true;
        } else {
          const auto start = Clock::now();
          s.horizon = std::make_shared<HorizonMap>(HorizonMap::build(field, view.sun.directionToSun));
          const glm::ivec2 g = s.horizon->gridSize();
          profiler.built("terrain horizon map " + std::to_string(g.x) + "x" + std::to_string(g.y) + " (" +
                         std::to_string(msSince(start)) + " ms): first use or the sun moved");
        }
      }

      if (!fog) return;
      // The fog's table over (s_front, s_back, length): colour from the top
      // (s = 0) to the bottom (s = 1) colour, extinction linear in s.
      const float maxLength = std::sqrt(2.0f) * std::max(field.extent().x, field.extent().y) + 2.0f * float(s.lod->fog()->maxHeight());
      const uint64_t key = hashFloats({fog->extinction, fog->bottomColor.x, fog->bottomColor.y, fog->bottomColor.z,
                                       fog->topColor.x, fog->topColor.y, fog->topColor.z, float(fog->tableValues),
                                       float(fog->tableLengths), maxLength});
      if (!s.fogTable || s.fogTableKey != key) {
        const auto start = Clock::now();
        auto tf = TransferFunction::create({{0.0, fog->topColor}, {1.0, fog->bottomColor}},
                                           {{0.0, 0.0}, {1.0, -std::expm1(-double(fog->extinction))}}, "ground fog");
        if (!tf) return;
        PreintegrationParams p;
        p.resolution = fog->tableValues;
        p.valueMin = 0.0;
        p.valueMax = 1.0;
        p.method = PreintegrationMethod::Exact;
        p.exactSubdivisions = 2;
        s.fogTable = std::make_shared<PreintegrationTable3D>(PreintegrationTable3D::build(*tf, p, fog->tableLengths, maxLength));
        s.fogTableKey = key;
        profiler.built("ground-fog pre-integration table " + std::to_string(fog->tableValues) + "^2 x " +
                       std::to_string(fog->tableLengths) + " (" + std::to_string(msSince(start)) + " ms): " +
                       "first use or the fog changed");
      }
    });
  });
  // The frame: what the view prepared, as tiles to draw and the fog medium.
  engine.addExtractor("terrain", [resources](const Registry& registry, FrameDescription& frame, Profiler& profiler) {
    const auto view = registry.view<Terrain>();
    if (view.empty() || !frame.hasCamera) return;
    view.each([&](Entity e, const Terrain& terrain) {
      if (!terrain.field) return;
      const GroundFog* fog = registry.tryGet<GroundFog>(e);
      const TerrainResources::State* prepared = resources->prepared(terrain.field, fog);
      if (!prepared) return;
      const TerrainResources::State& s = *prepared;
      const HeightField& field = *terrain.field;
      const vec3 offset = terrainOffset(registry, e, field);
      const CameraView& cam = frame.camera;
      // A camera under the surface sees only rock (path_check.h reports it).
      const vec3 centre = offset + vec3(0.5f * field.extent().x, 0.0f, 0.5f * field.extent().y);
      const std::optional<float> ground = terrainSurfaceHeight(field, centre, cam.position.x, cam.position.z);
      if (ground && cam.position.y < *ground && !frame.insideSolid.present) {
        const Name* name = registry.tryGet<Name>(e);
        frame.insideSolid = InsideSolid{true, terrain.material.rock,
                                        "terrain '" + (name ? name->value : "#" + std::to_string(e.index)) + "'"};
      }
      std::shared_ptr<const SunHorizon> horizon;
      if (terrain.shadows == TerrainShadows::Horizon && s.horizon && frame.sun.present &&
          s.horizon->directionToSun() == frame.sun.directionToSun)
        horizon = std::make_shared<TerrainSunHorizon>(s.horizon, offset);
      for (const TerrainTile& tile : s.mesh.tiles) {
        const auto it = s.tiles.find(tile.node);
        if (it == s.tiles.end()) continue;
        MeshDraw draw;
        draw.asset = it->second.second;
        draw.transform = glm::translate(mat4(1.0f), offset + tile.origin);
        draw.entity = e.index;
        draw.sunHorizon = horizon;
        frame.meshes.push_back(std::move(draw));
      }
      profiler.counter("terrain/refinedNodes", double(s.lod->refinedNodes()));
      profiler.counter("terrain/triangles", double(s.mesh.triangles()));
      profiler.counter("terrain/tiles", double(s.mesh.tiles.size()));
      profiler.counter("terrain/tilesRebuilt", double(s.tilesRebuilt));

      if (!fog || !s.fogTable) return;
      FogFrameData d;
      d.prisms = s.mesh.fogPrisms;
      d.worldOffset = offset;
      d.topScalar = fog->profile == FogProfile::Linear ? 0.0f : 1.0f;
      d.render = fog->render;
      d.terminationTransmittance = fog->terminationTransmittance;
      d.resolution = fog->resolution;
      const vec3 sky = frame.sky.irradiance(vec3(0.0f, 1.0f, 0.0f));
      const vec3 sun = frame.sun.present ? frame.sun.irradiance * std::max(0.0f, frame.sun.directionToSun.y) : vec3(0.0f);
      d.lightScale = (sky + sun) * (1.0f / kPi);
      d.skyLight = sky * (1.0f / kPi);
      d.sunLight = sun * (1.0f / kPi);
      d.table = s.fogTable;
      d.storage = s.fogStorage[frame.frameIndex % 2];
      d.ground = s.lod->terrainField();
      d.thickness = s.lod->fogField();
      d.extinction = fog->extinction;
      d.bottomColor = fog->bottomColor;
      d.topColor = fog->topColor;
      const HeightField& F = *s.lod->fog();
      d.bounds = Aabb{offset + vec3(0.0f, field.minHeight(), 0.0f),
                      offset + vec3(field.extent().x, field.maxHeight() + F.maxHeight(), field.extent().y)};
      profiler.counter("fog/prismsEmitted", double(d.prisms.size()));
      frame.media.push_back(std::make_unique<FogMedium>(std::move(d)));
      frame.media.back()->setEntity(e.index);
    });
  });
}

}  // namespace nimbus
