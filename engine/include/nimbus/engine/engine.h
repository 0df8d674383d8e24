// The engine: a registry, the systems that update it, and the extractors
// that turn it into a FrameDescription. The frame loop runs named phases:
//   input (front ends), update (systems), extract, render, output, UI/present.
// Engine owns update and extract; Renderer (renderer.h) owns render; front
// ends (CLI, editor) own input, output and presentation, and change the
// world only between frames.
//
// Subsystems plug in without the engine knowing them: they add systems to
// systems() and extractors with addExtractor().
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/frame.h"
#include "nimbus/engine/profiler.h"
#include "nimbus/engine/systems.h"

namespace nimbus {

// What a subsystem keeps between frames (its derived-data cache and
// per-entity state), owned by the engine so that `--stats` and `nimbus
// info` can say what each holds.
struct ModuleReport {
  std::string name;     // "terrain", "volumes"
  size_t bytes = 0;     // memory held
  std::string summary;  // e.g. "1 terrain state"
};
class EngineModule {
 public:
  virtual ~EngineModule() = default;
  virtual ModuleReport report() const = 0;
};

class Engine {
 public:
  // fn appends what rendering needs from the registry to the frame. Derived
  // data it builds (tables, acceleration structures) is reported with
  // profiler.built(...).
  using Extractor = std::function<void(const Registry&, FrameDescription&, Profiler&)>;

  // Registers the engine's own systems (camera path playback) and extractors
  // (camera, sun and sky, meshes, homogeneous media).
  explicit Engine(Registry registry = Registry{});

  Registry& registry() { return registry_; }
  const Registry& registry() const { return registry_; }
  SystemScheduler& systems() { return systems_; }
  const SystemScheduler& systems() const { return systems_; }

  void addExtractor(std::string name, Extractor fn);
  std::vector<std::string> extractorNames() const;
  // A subsystem's state between frames (kept alive by the engine).
  void addModule(std::shared_ptr<const EngineModule> module) { modules_.push_back(std::move(module)); }
  std::vector<ModuleReport> moduleReports() const;

  // Update phase: runs the systems ("update/<system>" in the profiler).
  void update(const FrameTime& time, Profiler& profiler);
  // Extract phase ("extract"): a snapshot for an image of width x height.
  FrameDescription extract(const FrameTime& time, int width, int height, Profiler& profiler) const;

  // Scene-time range the scene's camera paths cover ([0, 0] without paths).
  double pathStart() const;
  double pathEnd() const;

 private:
  Registry registry_;
  SystemScheduler systems_;
  std::vector<std::pair<std::string, Extractor>> extractors_;
  std::vector<std::shared_ptr<const EngineModule>> modules_;
};

}  // namespace nimbus
