#include "scene_loading.h"

#include "commands.h"
#include "nimbus/engine/renderer.h"

#include <cstdio>
#include <fstream>

#include <nlohmann/json.hpp>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/engine/atomic_file.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/content/path_check.h"
#include "nimbus/engine/components.h"

namespace nimbus::app {

const SceneSchema& sceneSchema() { return fullSceneSchema(); }

int fail(const Error& e) {
  for (const Diagnostic& d : e.diagnostics()) std::fprintf(stderr, "nimbus: error: %s\n", d.format().c_str());
  return 1;
}

Status writeText(const std::filesystem::path& file, const std::string& text) { return writeTextAtomically(file, text); }

void addMemoryLimitOption(CLI::App* sub) {
  sub->add_option_function<std::string>(
         "--memory-limit",
         [](const std::string& text) {
           char* end = nullptr;
           const double v = std::strtod(text.c_str(), &end);
           const std::string unit(end);
           const double scale = unit == "" || unit == "B" ? 1.0
                                : unit == "K" || unit == "KB" ? 1024.0
                                : unit == "M" || unit == "MB" ? 1048576.0
                                : unit == "G" || unit == "GB" ? 1073741824.0
                                : unit == "T" || unit == "TB" ? 1099511627776.0
                                                              : -1.0;
           if (end == text.c_str() || scale < 0.0 || !(v > 0.0) || !std::isfinite(v * scale) || v * scale > 1.8e19)
             throw CLI::ValidationError("--memory-limit", "expected a size such as 512M, 8G or 1.5T, got '" + text + "'");
           setMemoryLimit(uint64_t(v * scale));
         },
         "the most memory one allocation sized by the input may take, e.g. 8G (default: half of this machine's " +
             formatBytes(physicalMemory()) + ")")
      ->type_name("SIZE");
}

Result<LoadedScene> loadSceneArgument(const std::string& argument) {
  LoadedScene out;
  Result<Registry> registry = Error("", "", "no scene");
  if (argument.empty()) {
    registry = makeDefaultScene();
    out.label = "built-in default scene";
  } else if (argument.rfind("builtin:", 0) == 0) {
    const std::string name = argument.substr(8);
    registry = makeBuiltinScene(name);
    out.label = "built-in scene '" + name + "'";
  } else {
    registry = loadScene(argument, sceneSchema());
    out.label = argument;
  }
  if (!registry) return registry.error();
  out.engine = createEngine(std::move(registry).value());
  return out;
}

bool parseSize(const std::string& text, int& width, int& height) {
  const auto x = text.find('x');
  if (x == std::string::npos) return false;
  try {
    size_t a = 0, b = 0;
    width = std::stoi(text.substr(0, x), &a);
    height = std::stoi(text.substr(x + 1), &b);
    if (a != x || b != text.size() - x - 1) return false;
  } catch (...) {
    return false;
  }
  return width > 0 && height > 0 && width <= 16384 && height <= 16384;
}

namespace {

// The built-in scene a scene argument is, or starts from (a scene file's
// "base": "builtin:<name>"); "" for a scene of its own. The file was
// loaded already, so a file that does not read here has no base.
std::string builtinSceneOf(const std::string& sceneArgument) {
  if (sceneArgument.empty()) return "default";
  if (sceneArgument.rfind("builtin:", 0) == 0) return sceneArgument.substr(8);
  std::ifstream in(sceneArgument);
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (!j.is_object() || !j.contains("base") || !j["base"].is_string()) return "";
  const std::string base = j["base"].get<std::string>();
  return base.rfind("builtin:", 0) == 0 ? base.substr(8) : "";
}

}  // namespace

Status applyCameraPath(Engine& engine, const std::string& file, const std::string& sceneArgument) {
  Registry& r = engine.registry();
  const Entity camera = r.view<Camera, Transform>().front();
  if (!camera.valid()) return Error(file, "", "the scene has no camera to move along the path");
  Result<CameraPathCurve> curve = Error(file, "", "no path");
  if (file.rfind("builtin:", 0) == 0) {
    const std::string name = file.substr(8);
    const BuiltinPathInfo* info = findBuiltinPath(name);
    if (!info) {
      std::string names;
      for (const BuiltinPathInfo& p : builtinPaths()) names += (names.empty() ? "" : ", ") + p.name;
      return Error(file, "", "no such built-in path (there are: " + names + ")");
    }
    const std::string scene = builtinSceneOf(sceneArgument);
    if (!info->belongsTo(scene)) {
      std::string scenes = "builtin:" + info->scene;
      for (const std::string& other : info->alsoIn) scenes += ", builtin:" + other;
      return Error(file, "", "this path belongs to " + scenes + " (run it with " +
                                 (info->alsoIn.empty() ? "that scene" : "one of them") + ")");
    }
    const CameraPath* own = r.tryGet<CameraPath>(camera);
    if (!own || !own->curve) return Error(file, "", "the scene's camera has no path to cut it from");
    curve = makeBuiltinPath(name, *own->curve);
  } else {
    curve = loadCameraPath(file);
  }
  if (!curve) return curve.error();
  if (curve->clampAboveTerrain()) curve = clampPathAboveTerrain(r, *curve, *curve->clampAboveTerrain());
  r.emplace<CameraPath>(camera, CameraPath{std::make_shared<CameraPathCurve>(std::move(curve).value())});
  return Ok{};
}

std::vector<std::string> pathObstructionLines(const Engine& engine, const std::vector<double>& times,
                                              float clearance) {
  std::vector<std::string> lines;
  Entity camera;
  const CameraPathCurve* path = activeCameraPath(engine.registry(), &camera);
  if (!path) return lines;
  for (const PathObstruction& o : findPathObstructions(engine.registry(), *path, times, clearance, camera))
    lines.push_back(describe(o));
  return lines;
}

void printPathWarnings(const std::vector<std::string>& lines, const char* program) {
  bool underTerrain = false;
  for (const std::string& l : lines) {
    std::fprintf(stderr, "%s: warning: %s\n", program, l.c_str());
    underTerrain = underTerrain || l.find("under terrain") != std::string::npos;
  }
  if (underTerrain)
    std::fprintf(stderr, "%s: warning: frames under a terrain show only its rock colour (camera/insideSolid in the timings)\n",
                 program);
}

void warnPathObstructions(const Engine& engine, const std::vector<double>& times, const char* program) {
  printPathWarnings(pathObstructionLines(engine, times), program);
}

void MediaShadowOptions::add(CLI::App* sub) {
  sub->add_option("--media-shadows", mode,
                  "sun shadows cast by clouds, fog and volume actors: off, coarse (a sun-space map per medium), exact "
                  "(optical depth per shadow ray)")
      ->capture_default_str()
      ->check(CLI::IsMember({"off", "coarse", "exact"}));
  sub->add_option("--shadow-map", mapResolution, "texels per side of the coarse media shadow maps")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  sub->add_option("--light-shafts", lightShafts,
                  "sunlight inside fog and clouds shadowed by terrain, meshes and the other media: off, coarse (a "
                  "sun-space depth map of the surfaces, looked up at the media's vertices and along the rays where a "
                  "shadow's edge crosses), fine (the same maps along every pixel's ray), exact (rays)")
      ->capture_default_str()
      ->check(CLI::IsMember({"off", "coarse", "fine", "exact"}));
  sub->add_option("--light-shaft-map", lightShaftMap, "texels per side of the surfaces' sun-space depth map (coarse and fine light shafts)")
      ->capture_default_str()
      ->check(CLI::Range(1, 8192));
}

void MediaShadowOptions::apply(RenderSettings& settings) const {
  settings.mediaShadows = mode == "off" ? MediaShadows::Off : mode == "exact" ? MediaShadows::Exact : MediaShadows::Coarse;
  settings.shadowMapResolution = mapResolution;
  settings.lightShafts = lightShafts == "off"     ? LightShafts::Off
                         : lightShafts == "fine"  ? LightShafts::Fine
                         : lightShafts == "exact" ? LightShafts::Exact
                                                  : LightShafts::Coarse;
  settings.lightShaftMapResolution = lightShaftMap;
}

}  // namespace nimbus::app
