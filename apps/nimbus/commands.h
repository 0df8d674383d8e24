// The subcommands of `nimbus`. Each add* function declares its options on
// the CLI11 app and returns the value it will run with.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>

#include "nimbus/engine/renderer.h"

namespace nimbus::app {

using Command = std::function<int()>;  // returns the exit status

Command addRenderCommand(CLI::App& app);
Command addInfoCommand(CLI::App& app);
Command addBenchCommand(CLI::App& app);
Command addCompareCommand(CLI::App& app);
Command addAccuracyCommand(CLI::App& app);

// --media-shadows, --shadow-map, --light-shafts and --light-shaft-map,
// shared by render and bench: they set `settings` when the command runs.
struct MediaShadowOptions {
  std::string mode = "coarse";
  int mapResolution = 128;
  std::string lightShafts = "coarse";
  int lightShaftMap = 512;
  void add(CLI::App* sub);
  void apply(RenderSettings& settings) const;
};

}  // namespace nimbus::app
