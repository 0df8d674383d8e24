// An engine with every subsystem plugged in, and the scene-file schema with
// every subsystem's components: what front ends, tests and benchmarks use
// so that no scene is rendered with a subsystem missing.
#pragma once

#include <memory>

#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"

namespace nimbus {

// Registers the terrain and volumes systems, extractors and modules on a new
// engine, after applying the camera paths' clampAboveTerrain (path_check.h).
std::unique_ptr<Engine> createEngine(Registry registry);

// Engine, terrain and volumes components (volumes open files through content's loaders).
const SceneSchema& fullSceneSchema();

}  // namespace nimbus
