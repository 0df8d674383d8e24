// The subcommands of `nimbus`. Each add* function declares its options on
// the CLI11 app and returns the value it will run with.
#pragma once

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <string>

#include "nimbus/engine/renderer.h"

namespace nimbus::app {

using Command = std::function<int()>;  // returns the exit status

// Exit statuses: 0 done, 1 an error in the input or while working, 2 a
// usage error (an unknown option, a value the option does not take).
inline constexpr int kExitUsage = 2;

// Refuses nan, inf and numbers beyond a double (CLI11's ranges let NaN
// through: every comparison with it is false).
inline const CLI::Validator kFiniteNumber(
    [](std::string& text) -> std::string {
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (end == text.c_str() || *end != '\0') return "expected a number, got '" + text + "'";
      if (!std::isfinite(v)) return "expected a finite number, got '" + text + "'";
      return "";
    },
    "FINITE");

Command addRenderCommand(CLI::App& app);
Command addInfoCommand(CLI::App& app);
Command addBenchCommand(CLI::App& app);
Command addCompareCommand(CLI::App& app);
Command addAccuracyCommand(CLI::App& app);
Command addMergeTimingsCommand(CLI::App& app);

// --media-shadows, --shadow-map, --light-shafts and --light-shaft-map,
// shared by render and bench: they set `settings` when the command runs.
struct MediaShadowOptions {
  std::string mode = "coarse";
  int mapResolution = 128;
  std::string lightShafts = "coarse";
  int lightShaftMap = 256;
  void add(CLI::App* sub);
  void apply(RenderSettings& settings) const;
};

}  // namespace nimbus::app
