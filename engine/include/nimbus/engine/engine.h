// The engine: a registry, the systems that update it, the view preparers
// that keep view-dependent state for it, and the extractors that turn it
// into a FrameDescription. The frame loop runs named phases:
//   input (front ends), update (systems), view, extract, render, output,
//   UI/present.
// Engine owns update, view and extract; Renderer (renderer.h) owns render;
// front ends (CLI, editor) own input, output and presentation, and change
// the world only between frames.
//
// The one-way frame: update writes the registry; view (prepareView) reads
// it and writes only the subsystems' own state (terrain refinement and its
// tiles, cloud C-LOD, derived data the frame will use); extract reads both
// and writes nothing but the frame.
//
// Subsystems plug in without the engine knowing them: they add systems to
// systems(), view preparers with addViewPreparer() and extractors with
// addExtractor().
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

class Engine;
class SceneSchema;

// What a subsystem keeps between frames (its derived-data cache and
// per-entity state), owned by the engine so that `--stats` and `nimbus
// info` can say what each holds.
struct ModuleReport {
  std::string name;     // "terrain", "volumes"
  size_t bytes = 0;     // memory held
  std::string summary;  // e.g. "1 terrain state"
};
// A subsystem in one object: its scene-file components, its systems, view
// preparers and extractors, and the state they keep between frames, which
// the engine owns (Engine::install) and reports.
class EngineModule : public std::enable_shared_from_this<EngineModule> {
 public:
  virtual ~EngineModule() = default;
  virtual ModuleReport report() const = 0;
  // Adds the scene-file components it parses to a schema.
  virtual void registerComponents(SceneSchema& /*schema*/) const {}
  // Adds its systems, view preparers and extractors (once per engine).
  virtual void install(Engine& /*engine*/) {}
};

class Engine {
 public:
  // fn appends what rendering needs from the registry to the frame. Derived
  // data it builds (tables, acceleration structures) is reported with
  // profiler.built(...).
  using Extractor = std::function<void(const Registry&, FrameDescription&, Profiler&)>;
  // fn prepares the state a subsystem keeps for the view: `view` is a frame
  // with only its camera (at the image size), sun and sky set.
  using ViewPreparer = std::function<void(const Registry&, const FrameDescription& view, Profiler&)>;

  // Registers the engine's own systems (camera path playback) and extractors
  // (camera, sun and sky, meshes, homogeneous media).
  explicit Engine(Registry registry = Registry{});

  Registry& registry() { return registry_; }
  const Registry& registry() const { return registry_; }
  SystemScheduler& systems() { return systems_; }
  const SystemScheduler& systems() const { return systems_; }

  void addExtractor(std::string name, Extractor fn);
  std::vector<std::string> extractorNames() const;
  // Registers fn to run in the view phase over the entities holding Cs
  // ("view/<name>" in the profiler; "not run" when there are none), or in
  // every frame without Cs (bookkeeping, such as dropping state unused).
  template <class... Cs>
  void addViewPreparer(std::string name, ViewPreparer fn) {
    std::function<bool(const Registry&)> hasWork = [](const Registry&) { return true; };
    if constexpr (sizeof...(Cs) > 0) hasWork = [](const Registry& r) { return !r.view<Cs...>().empty(); };
    preparers_.push_back(Preparer{std::move(name), std::move(fn), std::move(hasWork)});
  }
  // A subsystem's state between frames (kept alive by the engine).
  void addModule(std::shared_ptr<const EngineModule> module) { modules_.push_back(std::move(module)); }
  // Owns `module` and lets it add its systems, view preparers and extractors.
  void install(const std::shared_ptr<EngineModule>& module) {
    addModule(module);
    module->install(*this);
  }
  std::vector<ModuleReport> moduleReports() const;

  // Update phase: runs the systems ("update/<system>" in the profiler).
  void update(const FrameTime& time, Profiler& profiler);
  // View phase ("view"): the preparers, for the scene's camera at width x
  // height. After update, before extract.
  void prepareView(const FrameTime& time, int width, int height, Profiler& profiler);
  // Extract phase ("extract"): a snapshot for an image of width x height, of
  // the view prepareView() prepared last (it must have been called, at this
  // size, since the last update).
  FrameDescription extract(const FrameTime& time, int width, int height, Profiler& profiler) const;

  // Scene-time range the scene's camera paths cover ([0, 0] without paths).
  double pathStart() const;
  double pathEnd() const;

 private:
  Registry registry_;
  SystemScheduler systems_;
  std::vector<std::pair<std::string, Extractor>> extractors_;
  struct Preparer {
    std::string name;
    ViewPreparer fn;
    std::function<bool(const Registry&)> hasWork;
  };
  std::vector<Preparer> preparers_;
  // The size prepareView() last prepared (0 x 0: not since the last update).
  int preparedWidth_ = 0, preparedHeight_ = 0;
  std::vector<std::shared_ptr<const EngineModule>> modules_;
};

}  // namespace nimbus
