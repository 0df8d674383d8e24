// nimbus: render outdoor volumetric scenes on the CPU.
#include <unistd.h>

#include <cstdio>
#include <exception>
#include <filesystem>
#include <map>
#include <new>
#include <string>
#include <vector>

#include "commands.h"

int main(int argc, char** argv) {
  CLI::App app{
      "nimbus: a CPU scene renderer for outdoor volumetric effects (terrain, fog, clouds, volume actors).\n"
      "Run `nimbus render` to render the built-in default scene, `nimbus <command> --help` for details.",
      "nimbus"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("nimbus 0.1.0"));
  std::map<CLI::App*, nimbus::app::Command> commands;
  auto add = [&](nimbus::app::Command (*make)(CLI::App&)) {
    // Each add* registers one subcommand; remember which one it was.
    const size_t before = app.get_subcommands({}).size();
    nimbus::app::Command c = make(app);
    commands[app.get_subcommands({})[before]] = std::move(c);
  };
  add(nimbus::app::addRenderCommand);
  add(nimbus::app::addInfoCommand);
  add(nimbus::app::addBenchCommand);
  add(nimbus::app::addCompareCommand);
  add(nimbus::app::addAccuracyCommand);
  add(nimbus::app::addMergeTimingsCommand);
  // `nimbus edit ...` is `nimbus-editor ...` (the binary beside this one).
  CLI::App* edit = app.add_subcommand("edit", "open the editor: the same as nimbus-editor with these arguments "
                                              "(`nimbus edit --help` shows them)");
  edit->prefix_command();
  edit->set_help_flag();
  edit->allow_extras();
  commands[edit] = [edit, argv]() -> int {
    std::error_code ec;
    std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec) self = argv[0];
    const std::string editor = (self.parent_path() / "nimbus-editor").string();
    std::vector<std::string> args = {editor};
    for (const std::string& a : edit->remaining()) args.push_back(a);
    std::vector<char*> cargs;
    for (std::string& a : args) cargs.push_back(a.data());
    cargs.push_back(nullptr);
    execv(editor.c_str(), cargs.data());
    std::fprintf(stderr, "nimbus: error: cannot start %s (built with NIMBUS_BUILD_EDITOR?)\n", editor.c_str());
    return 1;
  };
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are "errors" with status 0; every usage error is 2.
    const int status = app.exit(e);
    return status == 0 ? 0 : nimbus::app::kExitUsage;
  }
  // The command boundary: whatever escapes a command is reported, never an abort.
  try {
    for (auto& [sub, run] : commands)
      if (sub->parsed()) return run();
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "nimbus: error: out of memory (the input asks for more than this machine can give; "
                         "see --memory-limit)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nimbus: error: %s\n", e.what());
    return 1;
  }
  return nimbus::app::kExitUsage;
}
