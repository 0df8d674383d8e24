// The subcommands of `nimbus`. Each add* function declares its options on
// the CLI11 app and returns the value it will run with.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

namespace nimbus::app {

using Command = std::function<int()>;  // returns the exit status

Command addRenderCommand(CLI::App& app);
Command addInfoCommand(CLI::App& app);
Command addBenchCommand(CLI::App& app);
Command addCompareCommand(CLI::App& app);
Command addAccuracyCommand(CLI::App& app);

}  // namespace nimbus::app
