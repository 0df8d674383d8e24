#include <cstdio>
#include <memory>
#include <sstream>

#include "commands.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/path_check.h"
#include "nimbus/engine/components.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/volumes/volume_actor.h"
#include "scene_loading.h"

namespace nimbus::app {

namespace {

struct InfoOptions {
  std::string scene;
  bool builtins = false;
  bool schema = false;
  std::string path;
  bool checkPath = false;
  double fps = 30.0;
  float clearance = 0.0f;
  std::vector<float> at;  // x, z: the terrain heights there
};

std::string format(const char* fmt, double a, double b, double c) {
  char buf[96];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

// Where an entity's content lies in the world, for level authors placing
// things: the world box, and for grids their size and resampling.
std::string placement(const Registry& r, Entity e) {
  const Transform* t = r.tryGet<Transform>(e);
  const mat4 world = t ? t->matrix() : mat4(1.0f);
  auto box = [](const Aabb& b) {
    return format("world (%.6g, %.6g, %.6g)", b.min.x, b.min.y, b.min.z) + format(" to (%.6g, %.6g, %.6g)", b.max.x, b.max.y, b.max.z);
  };
  std::string out;
  if (const Terrain* terrain = r.tryGet<Terrain>(e); terrain && terrain->field) {
    const HeightField& f = *terrain->field;
    const glm::ivec2 src = f.sourceSize();
    const vec3 centre = t ? t->position : vec3(0.0f);
    const vec2 x = f.extent();
    out += "  [" + std::to_string(f.size()) + "^2 grid";
    if (src != glm::ivec2(f.size())) out += " resampled from " + std::to_string(src.x) + "x" + std::to_string(src.y);
    out += format(", %.6g x %.6g m, spacing %.4g", x.x, x.y, f.spacing().x) + format(" x %.4g m, heights %.6g to %.6g m, ", f.spacing().y, f.minHeight(), f.maxHeight()) +
           box(Aabb{centre + vec3(-0.5f * x.x, f.minHeight(), -0.5f * x.y), centre + vec3(0.5f * x.x, f.maxHeight(), 0.5f * x.y)}) + "]";
  }
  if (const VolumeActor* a = r.tryGet<VolumeActor>(e); a && a->grid) {
    const VolumeGrid& g = *a->grid;
    const vec3 x = g.extent();
    out += "  [" + std::to_string(g.dims().x) + "x" + std::to_string(g.dims().y) + "x" + std::to_string(g.dims().z) + " " +
           voxelTypeName(g.sourceType()) + format(", %.4g x %.4g x %.4g m, ", x.x, x.y, x.z) +
           format("values %.6g to %.6g%.0s, ", g.minValue(), g.maxValue(), 0.0) +
           (a->transferFunction ? format("transfer function over %.6g to %.6g%.0s (presets: the 0.5th to 99.5th percentile), ",
                                         a->transferFunction->minValue(), a->transferFunction->maxValue(), 0.0)
                                : std::string()) +
           box(transformAabb(world, Aabb{-0.5f * x, 0.5f * x})) + "]";
  }
  if (const Cloud* c = r.tryGet<Cloud>(e); c && c->field) {
    const vec3 x = c->field->extent();
    out += "  [" + std::to_string(c->field->dims().x) + "x" + std::to_string(c->field->dims().y) + "x" +
           std::to_string(c->field->dims().z) + format(" lattice, %.6g x %.6g x %.6g m, ", x.x, x.y, x.z) +
           box(transformAabb(world, Aabb{-0.5f * x, 0.5f * x})) + "]";
  }
  return out;
}

int runInfo(const InfoOptions& o) {
  if (o.builtins) {
    std::printf("built-in scenes (use as builtin:<name>):\n");
    for (const BuiltinSceneInfo& s : builtinScenes()) std::printf("  %-22s %s\n", s.name.c_str(), s.description.c_str());
    std::printf("built-in camera paths (use as --path builtin:<name> with their scene):\n");
    for (const BuiltinPathInfo& p : builtinPaths()) {
      std::string also;
      for (const std::string& other : p.alsoIn) also += (also.empty() ? " (also with builtin:" : ", builtin:") + other;
      if (!also.empty()) also += ")";
      std::printf("  %-22s builtin:%-12s %s%s\n", p.name.c_str(), p.scene.c_str(), p.description.c_str(), also.c_str());
    }
    return 0;
  }
  if (o.schema) {
    std::printf("scene-file components (docs/scene-format.md):\n");
    for (const std::string& k : sceneSchema().keys())
      std::printf("  %-20s %s\n", k.c_str(), sceneSchema().summary(k).c_str());
    return 0;
  }
  Result<LoadedScene> scene = loadSceneArgument(o.scene);
  if (!scene) return fail(scene.error());
  if (!o.path.empty())
    if (Status s = applyCameraPath(*scene->engine, o.path, o.scene); !s) return fail(s.error());
  const Engine& engine = *scene->engine;
  const Registry& r = engine.registry();
  std::printf("scene: %s\n", scene->label.c_str());
  std::printf("entities: %zu\n", r.entityCount());
  // Entities in creation order.
  for (uint32_t index = 0; index < 1u << 30; ++index) {
    bool found = false;
    for (uint32_t gen = 0; gen < 4 && !found; ++gen) {
      const Entity e{index, gen};
      if (!r.alive(e)) continue;
      found = true;
      const Name* name = r.tryGet<Name>(e);
      std::string components;
      for (std::string_view c : r.componentNames(e))
        if (c != "name") components += (components.empty() ? "" : ", ") + std::string(c);
      std::string extra = placement(r, e);
      if (const Mesh* m = r.tryGet<Mesh>(e); m && m->asset)
        extra = "  [" + std::to_string(m->asset->triangleCount()) + " triangles, " + m->asset->source + "]";
      if (const CameraPath* p = r.tryGet<CameraPath>(e); p && p->curve)
        extra += "  [path " + std::to_string(p->curve->keys().size()) + " keys, " +
                 std::to_string(p->curve->duration()) + " s]";
      std::printf("  #%-3u %-16s %s%s\n", index, name ? name->value.c_str() : "-", components.c_str(), extra.c_str());
    }
    if (!found && index >= r.entityCount() * 2 + 16) break;
  }
  if (o.at.size() == 2) {
    std::printf("terrain height at x = %g, z = %g:\n", double(o.at[0]), double(o.at[1]));
    size_t terrains = 0;
    r.view<Terrain>().each([&](Entity e, const Terrain& t) {
      if (!t.field) return;
      ++terrains;
      const Name* name = r.tryGet<Name>(e);
      const Transform* tr = r.tryGet<Transform>(e);
      const std::optional<float> y = terrainSurfaceHeight(*t.field, tr ? tr->position : vec3(0.0f), o.at[0], o.at[1]);
      if (y) std::printf("  %-16s y = %.3f m\n", name ? name->value.c_str() : "-", double(*y));
      else std::printf("  %-16s outside it\n", name ? name->value.c_str() : "-");
    });
    if (!terrains) std::printf("  (the scene has no terrain)\n");
  }
  std::printf("systems (update phase):\n");
  for (const auto& s : engine.systems().describe(r)) {
    std::string comps;
    for (const std::string& c : s.components) comps += (comps.empty() ? "" : ", ") + c;
    std::printf("  %-20s needs %-28s %s\n", s.name.c_str(), comps.c_str(),
                s.wouldRun ? "runs" : "not run (no entities)");
  }
  // One update, view and extract at the path's start, as a render's first frame.
  Profiler scratch;
  const FrameTime first{0, engine.pathStart(), 0.0};
  scratch.beginFrame(0, first.seconds);
  scene->engine->update(first, scratch);
  scene->engine->prepareView(first, 64, 64, scratch);
  FrameDescription frame = engine.extract(first, 64, 64, scratch);
  std::printf("render passes: surfaces (%zu mesh draws), media (%zu), camera %s, sun %s\n", frame.meshes.size(),
              frame.media.size(), frame.hasCamera ? "yes" : "MISSING", frame.sun.present ? "yes" : "no");
  for (const auto& m : frame.media) std::printf("  medium %s\n", std::string(m->kind()).c_str());
  // The view and extract phases' own work (terrain refinement, fog prisms, cloud meshes) for that 64x64 frame.
  scratch.endFrame();
  if (const FrameProfile* f = scratch.lastFrame()) {
    for (const ProfileEntry& e : f->entries)
      if (e.ran && (e.name.rfind("extract/", 0) == 0 || e.name.rfind("view/", 0) == 0)) std::printf("  %-28s %8.2f ms\n", e.name.c_str(), e.milliseconds);
    for (const ProfileCounter& c : f->counters) std::printf("  %-28s %10.0f\n", c.name.c_str(), c.value);
  }
  std::printf("modules (state held after one 64x64 frame):\n");
  for (const ModuleReport& m : engine.moduleReports())
    std::printf("  %-10s %10.1f MB  %s\n", m.name.c_str(), double(m.bytes) / 1048576.0, m.summary.c_str());
  if (engine.pathEnd() > engine.pathStart())
    std::printf("camera path: %.2f s to %.2f s\n", engine.pathStart(), engine.pathEnd());
  if (o.checkPath) {
    const CameraPathCurve* curve = activeCameraPath(r);
    if (!curve) {
      std::printf("camera path: none (the active camera has no path)\n");
    } else {
      const std::vector<double> times = pathFrameTimes(*curve, o.fps);
      const std::vector<std::string> lines = pathObstructionLines(engine, times, o.clearance);
      std::printf("camera path check (%zu frames at %g fps, %g m clearance, against every terrain and mesh): %s\n",
                  times.size(), o.fps, double(o.clearance), lines.empty() ? "clear" : "the camera goes into the ground");
      for (const std::string& l : lines) std::printf("  %s\n", l.c_str());
    }
  }
  return 0;
}

}  // namespace

Command addInfoCommand(CLI::App& app) {
  auto o = std::make_shared<InfoOptions>();
  CLI::App* sub = app.add_subcommand("info", "Show what a scene contains and which systems it will run.");
  addMemoryLimitOption(sub);
  sub->add_option("scene", o->scene, "scene file or builtin:<name> (default: the built-in default scene)");
  sub->add_flag("--builtins", o->builtins, "list the built-in scenes and camera paths");
  sub->add_flag("--schema", o->schema, "list the scene-file components");
  CLI::Option* path = sub->add_option("--path", o->path,
                                      "check this camera path (a file, builtin:<name>, or 'scene' for the scene's own): "
                                      "list the times where the camera is under a terrain or inside a mesh");
  sub->add_option("--fps", o->fps, "frame rate at which --path is sampled")->capture_default_str()->check(kFiniteNumber & CLI::Range(0.01, 10000.0));
  sub->add_option("--clearance", o->clearance, "with --path: closer than this many metres above a surface counts as under it")
      ->capture_default_str()
      ->check(kFiniteNumber & CLI::Range(0.0f, 1e5f));
  sub->add_option("--at", o->at, "x,z in world metres: print each terrain's surface height there (for placing entities)")
      ->delimiter(',')
      ->expected(2)
      ->check(kFiniteNumber & CLI::Range(-kMaxCoordinate, kMaxCoordinate));
  return [o, path] {
    o->checkPath = path->count() > 0;
    if (o->path == "scene") o->path.clear();
    return runInfo(*o);
  };
}

}  // namespace nimbus::app
