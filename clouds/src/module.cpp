#include "nimbus/clouds/module.h"

#include <chrono>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include "nimbus/clouds/cloud.h"
#include "nimbus/clouds/cloud_medium.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/memory_budget.h"

namespace nimbus {

namespace {

const std::vector<std::pair<std::string, CloudLighting>> kLightingNames = {
    {"single-scattering", CloudLighting::SingleScattering}, {"paper", CloudLighting::Paper}};
const std::vector<std::pair<std::string, CloudRenderMode>> kRenderNames = {
    {"projected", CloudRenderMode::Projected}, {"ray", CloudRenderMode::RayCast}, {"reference", CloudRenderMode::Reference}};

void parseCloud(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx, const CloudsContent& content) {
  Cloud c = ctx.start<Cloud>(reg, e);
  const size_t before = r.diagnostics().count();
  if (!r.has("source") && !c.field) r.error("", "missing key 'source' ({\"procedural\": {...}} or {\"vdb\": file})");
  if (auto src = r.object("source")) {
    if (src->has("procedural") == src->has("vdb")) {
      src->error("", "give exactly one of 'procedural' and 'vdb'");
    } else if (src->has("procedural")) {
      ProceduralCloudParams p;
      if (auto pr = src->object("procedural")) {
        if (const auto d = pr->integers("dims", 3, 3, 1 << 16)) p.dims = glm::ivec3(int((*d)[0]), int((*d)[1]), int((*d)[2]));
        p.cellSize = float(pr->numberInRange("cellSize", p.cellSize, 0.0, 1e6, true));
        p.seed = uint32_t(pr->integer("seed", p.seed, 0, 1000000000));
        p.coverage = float(pr->numberInRange("coverage", p.coverage, 0.0, 1.0));
        pr->finish();
      }
      if (r.diagnostics().count() == before) {
        auto field = content.proceduralCloud(p);
        if (!field)
          for (const Diagnostic& d : field.error().diagnostics()) src->error("procedural", d.message);
        else
          c.field = *field;
      }
    } else {
      const std::optional<std::string> file = src->string("vdb");
      VdbImportParams p;
      p.cellSize = float(src->numberInRange("cellSize", 0.0, 0.0, 1e6));
      p.maxCells = int(src->integer("maxCells", p.maxCells, 4, 4096));
      p.gridName = src->string("grid", "");
      if (file && r.diagnostics().count() == before) {
        auto field = content.vdbCloud(ctx.resolve(*file), p);
        if (!field)
          for (const Diagnostic& d : field.error().diagnostics()) src->error("vdb", d.format());
        else
          c.field = *field;
      }
    }
    src->finish();
  }
  c.lighting = readChoice(r, "lighting", c.lighting, kLightingNames);
  c.render = readChoice(r, "render", c.render, kRenderNames);
  c.lod.accuracy = float(r.numberInRange("accuracy", c.lod.accuracy, 0.0, 1e9));
  c.lod.minimumAccuracy = float(r.numberInRange("minimumAccuracy", c.lod.minimumAccuracy, 1.0, 1e6));
  c.lod.morphing = r.boolean("morphing", c.lod.morphing);
  c.extinction = float(r.numberInRange("extinction", c.extinction, 0.0, 13.0));
  c.densityThreshold = float(r.numberInRange("densityThreshold", c.densityThreshold, 0.0, 1.0, false, true));
  c.zeroOpacityTest = r.boolean("zeroOpacityTest", c.zeroOpacityTest);
  c.terminationTransmittance =
      float(r.numberInRange("earlyTermination", c.terminationTransmittance, 0.0, 1.0, false, true));
  c.ambient = float(r.numberInRange("ambient", c.ambient, 0.0, 1.0));
  c.darkColor = r.nonNegativeVec3("darkColor", c.darkColor);
  c.brightColor = r.nonNegativeVec3("brightColor", c.brightColor);
  c.tableValues = int(r.integer("tableValues", c.tableValues, 2, 1024));
  c.tableLengths = int(r.integer("tableLengths", c.tableLengths, 2, 4096));
  c.resolution = readChoice(r, "resolution", c.resolution, projectionResolutionNames());
  // The 3D table: tableValues^2 x tableLengths samples.
  if (Status fits = checkMemory({uint64_t(c.tableValues), uint64_t(c.tableValues), uint64_t(c.tableLengths),
                                 sizeof(PreintegratedSample)},
                                "a pre-integration table of " + std::to_string(c.tableValues) + "x" +
                                    std::to_string(c.tableValues) + "x" + std::to_string(c.tableLengths));
      !fits)
    r.error("tableValues", fits.error().diagnostics().front().message);
  r.finish();
  if (r.diagnostics().count() == before && c.field) reg.emplace<Cloud>(e, std::move(c));
}

// Every member but the source (the density field's procedure or file).
ComponentMembers writeCloud(const Cloud& c) {
  using ojson = nlohmann::ordered_json;
  auto v3 = [](const vec3& v) { return ojson::array({v.x, v.y, v.z}); };
  return {ojson{{"lighting", choiceName(c.lighting, kLightingNames)},
                {"render", choiceName(c.render, kRenderNames)},
                {"accuracy", c.lod.accuracy},
                {"minimumAccuracy", c.lod.minimumAccuracy},
                {"morphing", c.lod.morphing},
                {"extinction", c.extinction},
                {"densityThreshold", c.densityThreshold},
                {"zeroOpacityTest", c.zeroOpacityTest},
                {"earlyTermination", c.terminationTransmittance},
                {"ambient", c.ambient},
                {"darkColor", v3(c.darkColor)},
                {"brightColor", v3(c.brightColor)},
                {"tableValues", c.tableValues},
                {"tableLengths", c.tableLengths},
                {"resolution", choiceName(c.resolution, projectionResolutionNames())}},
          true};
}

mat4 cloudWorldFromIndex(const Registry& registry, Entity e, const CloudField& field) {
  const Transform* t = registry.tryGet<Transform>(e);
  const mat4 placement = t ? t->matrix() : mat4(1.0f);
  return placement * glm::translate(mat4(1.0f), -0.5f * field.extent()) * glm::scale(mat4(1.0f), vec3(field.cellSize()));
}

// World frustum planes (dot(n, p) >= d inside) moved into a grid's index space.
std::vector<vec4> frustumInIndexSpace(const CameraView& cam, const mat4& worldFromIndex) {
  std::vector<vec4> planes;
  const vec3 eye = cam.position, fwd = cam.forward();
  const vec3 corners[4] = {cam.ray(0.0f, 0.0f).direction, cam.ray(float(cam.width), 0.0f).direction,
                           cam.ray(float(cam.width), float(cam.height)).direction, cam.ray(0.0f, float(cam.height)).direction};
  std::vector<vec4> world;
  world.push_back(vec4(fwd, glm::dot(fwd, eye) + cam.nearPlane));
  for (int i = 0; i < 4; ++i) {
    vec3 n = glm::cross(corners[i], corners[(i + 1) % 4]);
    if (glm::dot(n, fwd) < 0.0f) n = -n;
    world.push_back(vec4(n, glm::dot(n, eye)));
  }
  const mat3 a(worldFromIndex);
  const vec3 t(worldFromIndex[3]);
  for (const vec4& w : world) planes.push_back(vec4(glm::transpose(a) * vec3(w), w.w - glm::dot(vec3(w), t)));
  return planes;
}

}  // namespace

void registerCloudsComponents(SceneSchema& schema, CloudsContent content) {
  schema.add<Cloud>("cloud",
             "source ({procedural: {dims, cellSize, seed, coverage}} | {vdb: file, cellSize, maxCells, grid}), "
             "lighting (single-scattering, paper), render (projected, ray, reference), accuracy, minimumAccuracy, "
             "morphing, extinction, densityThreshold, zeroOpacityTest, earlyTermination, ambient, darkColor, brightColor, tableValues, tableLengths, resolution (full, half, quarter)",
             [content](JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
               parseCloud(r, reg, e, ctx, content);
             },
             writeCloud,
             nlohmann::ordered_json{{"source", {{"procedural", {{"dims", {49, 25, 49}}, {"cellSize", 20}, {"seed", 7}}}}}});
}

std::shared_ptr<CloudResources> registerCloudsSystems(Engine& engine) {
  auto module = std::make_shared<CloudsModule>();
  engine.install(module);
  return module->resources();
}

void CloudsModule::install(Engine& engine) {
  const std::shared_ptr<CloudResources> resources = resources_;
  // Clouds: lighting when the sun or the field changed, then the C-LOD refinement for the camera.
  // A cloud without a Transform sits at the identity (cloudWorldFromIndex).
  engine.systems().add<Cloud>("cloudLighting", [resources](Registry& registry, const FrameTime&, Profiler& profiler) {
    const Entity sunEntity = registry.view<Sun>().front();
    const vec3 towardsSunWorld = sunEntity.valid() ? glm::normalize(registry.get<Sun>(sunEntity).direction) : vec3(0, 1, 0);
    registry.view<Cloud>().each([&](Entity e, Cloud& c) {
      if (!c.field) return;
      CloudResources::CloudState& state = resources->cloudState(e, c.field);
      if (!state.lit || state.sourceVersion != c.field->version()) {
        // The entity's copy of the asset's density, lit below.
        state.lit = std::make_shared<CloudField>(*c.field);
        state.sourceVersion = c.field->version();
        state.lod.reset();
      }
      const mat4 worldFromIndex = cloudWorldFromIndex(registry, e, *c.field);
      const vec3 towardsSun = glm::normalize(glm::transpose(mat3(worldFromIndex)) * towardsSunWorld);
      const int model = int(c.lighting);
      const float params[3] = {c.ambient, c.extinction * c.field->cellSize(), c.densityThreshold};
      const bool same = state.lod && state.litVersion == c.field->version() && state.litModel == model &&
                        state.litTowardsSun == towardsSun && std::equal(params, params + 3, state.litParams);
      if (same) return;
      const auto start = std::chrono::steady_clock::now();
      const std::string why = !state.lod ? "first use" : state.litVersion != c.field->version() ? "the cloud changed" : "the sun or the lighting changed";
      // Copy on write: a frame snapshot (CloudFrameData) still reading the
      // copy keeps the light it was made with.
      if (state.lit.use_count() > (state.lod ? 2 : 1)) {
        state.lit = std::make_shared<CloudField>(*state.lit);
        state.lod.reset();
      }
      if (c.lighting == CloudLighting::Paper)
        lightCloudPaper(*state.lit, towardsSun, c.ambient);
      else
        lightCloudSingleScattering(*state.lit, towardsSun, c.ambient, params[1], c.densityThreshold);
      // Both fields drive the simplification: the errors follow the light.
      if (!state.lod)
        state.lod = std::make_unique<CloudLod>(state.lit, c.lod.minimumAccuracy);
      else
        state.lod->computeErrors(c.lod.minimumAccuracy);
      state.litVersion = c.field->version();
      state.litModel = model;
      state.litTowardsSun = towardsSun;
      std::copy(params, params + 3, state.litParams);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      profiler.built(std::string("cloud lighting (") + (c.lighting == CloudLighting::Paper ? "paper" : "single scattering") +
                     ") and C-LOD errors of " + c.field->source() + " (" + std::to_string(ms) + " ms): " + why);
    });
  });
  // Every frame, before the view's preparers use it: drop what the previous frame did not use.
  engine.addViewPreparer("unusedCloudData", [resources](const Registry&, const FrameDescription&, Profiler&) {
    resources->beginFrame();
  });
  // The view: each cloud's C-LOD refinement for the camera, the frame's
  // mesh (frustum-culled) and its table.
  engine.addViewPreparer<Cloud>("cloudLod", [resources](const Registry& registry, const FrameDescription& view,
                                                         Profiler& profiler) {
    if (!view.hasCamera) return;
    registry.view<Cloud>().each([&](Entity e, const Cloud& c) {
      if (!c.field) return;
      CloudResources::CloudState& state = resources->cloudState(e, c.field);
      if (!state.lod) return;  // not lit yet (the update phase did not run)
      const auto start = std::chrono::steady_clock::now();
      const mat4 worldFromIndex = cloudWorldFromIndex(registry, e, *c.field);
      const vec3 eye = vec3(glm::inverse(worldFromIndex) * vec4(view.camera.position, 1.0f));
      state.lod->update(eye, c.lod);
      profiler.counter("clouds/refinedNodes", double(state.lod->refinedNodes()));
      const auto refined = std::chrono::steady_clock::now();
      profiler.record("view/cloudRefine", std::chrono::duration<double, std::milli>(refined - start).count());
      const float fmax = c.field->maxDensity();
      const float zeroDensity = c.densityThreshold * fmax;
      state.mesh = c.render == CloudRenderMode::Reference
                       ? nullptr
                       : std::make_shared<const CloudMesh>(state.lod->mesh(
                             eye, frustumInIndexSpace(view.camera, worldFromIndex), c.zeroOpacityTest ? zeroDensity : -INFINITY));
      // The 3D table over (g_front, g_back, length): colour from the light
      // ramp, constant extinction per metre; lengths up to a root's diagonal.
      const double alpha = -std::expm1(-double(c.extinction));
      std::vector<ColorPoint> ramp;
      for (int i = 0; i <= 16; ++i) {
        const float g = float(i) / 16.0f;
        ramp.push_back({double(g), g * glm::mix(c.darkColor, c.brightColor, g)});
      }
      auto tf = TransferFunction::create(std::move(ramp), {{0.0, alpha}}, "cloud light ramp");
      if (!tf) return;
      PreintegrationParams p;
      p.resolution = c.tableValues;
      p.valueMin = 0.0;
      p.valueMax = 1.0;
      p.method = PreintegrationMethod::Exact;
      p.exactSubdivisions = 2;
      const float rootMetres = float(1 << c.field->rootLevel()) * glm::length(vec3(worldFromIndex[0])) * std::sqrt(3.0f);
      state.table = resources->table3D(*tf, p, c.tableLengths, rootMetres, profiler);
      profiler.record("view/cloudMesh",
                      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - refined).count());
    });
  });
  // The frame: what the view prepared, as one medium per cloud.
  engine.addExtractor("clouds", [resources](const Registry& registry, FrameDescription& frame, Profiler& profiler) {
    registry.view<Cloud>().each([&](Entity e, const Cloud& c) {
      if (!c.field) return;
      const CloudResources::CloudState* state = resources->preparedCloud(e, c.field);
      if (!state || !state->table) return;  // not lit and prepared (update and the view phase did not run)
      CloudFrameData d;
      d.field = state->lit;
      d.worldFromIndex = cloudWorldFromIndex(registry, e, *c.field);
      d.mode = c.render;
      d.zeroOpacityTest = c.zeroOpacityTest;
      d.terminationTransmittance = c.terminationTransmittance;
      d.resolution = c.resolution;
      d.storage = state->projection[frame.frameIndex % 2];
      const float fmax = c.field->maxDensity();
      d.zeroDensity = c.densityThreshold * fmax;
      d.densityScale = 1.0f / std::max(fmax - d.zeroDensity, 1e-30f);
      d.lightScale = frame.sun.present ? frame.sun.irradiance * (1.0f / kPi) : vec3(0.3f);
      d.ambient = c.ambient;
      d.mesh = state->mesh;
      d.table = state->table;
      profiler.counter("clouds/tetrahedra", d.mesh ? double(d.mesh->tetrahedra()) : 0.0);
      profiler.counter("clouds/leaves", d.mesh ? double(d.mesh->leaves.size()) : 0.0);
      frame.media.push_back(std::make_unique<CloudMedium>(std::move(d)));
      frame.media.back()->setEntity(e.index);
    });
  });
}

}  // namespace nimbus
