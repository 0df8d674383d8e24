// Shared by the commands: the schema with every subsystem's components, and
// loading a scene argument (a file, "builtin:<name>", or nothing for the
// default scene) into an Engine with every subsystem's systems.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "nimbus/engine/engine.h"
#include "nimbus/engine/scene_file.h"

namespace nimbus::app {

const SceneSchema& sceneSchema();

struct LoadedScene {
  std::unique_ptr<Engine> engine;
  std::string label;  // "built-in default scene", or the file name
};

Result<LoadedScene> loadSceneArgument(const std::string& argument);

// "1280x720" -> (1280, 720); false for anything else (sizes up to 16384).
bool parseSize(const std::string& text, int& width, int& height);

// Prints every diagnostic of `e` as "nimbus: error: ..." and returns 1.
int fail(const Error& e);
// Writes `text` to `file` whole or not at all (engine/atomic_file.h).
Status writeText(const std::filesystem::path& file, const std::string& text);

// --memory-limit SIZE on a command: sets the engine's memory limit
// (engine/memory_budget.h) when parsed.
void addMemoryLimitOption(CLI::App* sub);

// Replaces the camera path of the active camera with the one in `file`, or
// with a built-in path ("builtin:<name>", which must belong to the scene
// given as `sceneArgument`, the command's scene argument).
Status applyCameraPath(Engine& engine, const std::string& file, const std::string& sceneArgument);

// Where the active camera's path, at `times`, is under a terrain or inside a
// mesh (content/path_check.h), or less than `clearance` metres above one,
// one line each; empty when it stays clear or the camera has no path.
std::vector<std::string> pathObstructionLines(const Engine& engine, const std::vector<double>& times,
                                              float clearance = 0.0f);
// Prints those lines once as "<program>: warning: ..." on stderr.
void printPathWarnings(const std::vector<std::string>& lines, const char* program = "nimbus");
void warnPathObstructions(const Engine& engine, const std::vector<double>& times, const char* program = "nimbus");

}  // namespace nimbus::app
