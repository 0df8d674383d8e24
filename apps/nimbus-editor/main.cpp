// nimbus-editor: look at a scene interactively.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/path_check.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/editor/viewer.h"
#include "scene_loading.h"

int main(int argc, char** argv) {
  CLI::App app{"nimbus-editor: renders a scene on the CPU in a window (on its own thread, preview while anything\n"
               "moves, then full quality) with panels to pick entities, shape a volume's transfer function on its\n"
               "histogram, record and save camera paths, and save the scene. Needs a display (xvfb-run works).\n"
               "Keys: click picks; right-drag looks; WASD/arrows fly (wheel: speed); O orbits; K records a path key;\n"
               "Ctrl+Z/Ctrl+Y undo/redo; Ctrl+S saves. docs/editor.md has the rest.",
               "nimbus-editor"};
  std::string scene, size = "1280x720";
  nimbus::ViewerOptions options;
  app.add_option("scene", scene, "scene file or builtin:<name> (default: the built-in default scene)");
  app.add_option("--size", size, "window size WIDTHxHEIGHT")->capture_default_str();
  app.add_option("--scale", options.renderScale, "rendered resolution relative to the window")
      ->capture_default_str()
      ->check(CLI::Range(0.05f, 1.0f));
  app.add_option("--threads", options.render.threads, "render threads (0 = all cores)")->check(CLI::Range(0, 1024));
  app.add_option("--frames", options.frames, "quit after N frames (0 = when the window closes)")->check(CLI::Range(0, 100000000));
  app.add_option("--screenshot", options.screenshot, "write the window of the last frame to this PNG (with --frames or --script)");
  app.add_option("--script", options.script, "run the editing commands in this file, then quit (docs/editor.md)");
  app.add_option("--stats", options.statsFile, "write UI statistics (frames, missed UI frames, edit latencies) as JSON at exit");
  app.add_option("--preview-scale", options.previewScale, "preview resolution relative to the full one while moving")
      ->capture_default_str()
      ->check(CLI::Range(0.05f, 1.0f));
  bool noCancel = false;
  app.add_flag("--no-cancel", noCancel,
               "let a full-quality frame finish when the view or the scene changes while it renders (to compare; "
               "by default the change cancels it)");
  CLI11_PARSE(app, argc, argv);
  options.cancelRefinement = !noCancel;
  if (!nimbus::app::parseSize(size, options.windowWidth, options.windowHeight)) {
    std::fprintf(stderr, "nimbus-editor: error: --size: expected WIDTHxHEIGHT, got '%s'\n", size.c_str());
    return 2;
  }
  nimbus::Result<nimbus::app::LoadedScene> loaded = nimbus::app::loadSceneArgument(scene);
  if (!loaded) {
    for (const auto& d : loaded.error().diagnostics()) std::fprintf(stderr, "nimbus-editor: error: %s\n", d.format().c_str());
    return 1;
  }
  options.title = "nimbus - " + loaded->label;
  options.schema = &nimbus::fullSceneSchema();
  options.saveVoxels = [](const nimbus::VolumeGrid& grid, const std::filesystem::path& file) {
    return nimbus::writeNrrd(grid, file, true, nimbus::VoxelType::Float32);  // eroded values are fractional
  };
  if (scene.rfind("builtin:", 0) == 0)
    options.builtinName = scene.substr(8);
  else if (!scene.empty())
    options.sceneFile = scene;
  if (const nimbus::CameraPathCurve* path = nimbus::activeCameraPath(loaded->engine->registry())) {
    options.warnings = nimbus::app::pathObstructionLines(*loaded->engine, nimbus::pathFrameTimes(*path, 30.0));
    nimbus::app::printPathWarnings(options.warnings, "nimbus-editor");
  }
  return nimbus::runViewer(std::move(loaded->engine), options);
}
