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
#include <string>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/frame.h"
#include "nimbus/engine/profiler.h"
#include "nimbus/engine/systems.h"

namespace nimbus {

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
};

}  // namespace nimbus
