// The editor: a GLFW window with the CPU-rendered frame and Dear ImGui
// panels. The UI thread only draws and posts edits; the engine lives on
// the render thread (render_service.h), so the UI never waits for a frame.
//
// Panels: scene (entities, their components, the selected entity's
// transform and volume-actor knobs), transfer function (opacity curve over
// the volume's histogram, colour stops, window/level, presets, the
// pre-integration table), camera path (record, scrub, key times, save),
// performance (frame times, their graph, per-system timings, missed UI
// frames), files (save the scene, its transfer functions and path).
//
// Viewport: click to pick (surfaces through Embree, media by their bounds);
// right-drag to look and WASD / arrows to fly (speed on the wheel); O
// toggles orbiting the selected entity (left-drag orbits, wheel zooms);
// K records a path key; Ctrl+Z / Ctrl+Y undo and redo; Ctrl+S saves.
//
// Script mode (--script FILE) feeds the same operations from a file, one
// command per line, for tests and automation (docs/editor.md lists them).
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/engine.h"
#include "nimbus/engine/result.h"
#include "nimbus/engine/renderer.h"
#include "nimbus/engine/scene_file.h"

namespace nimbus {

class VolumeGrid;

struct ViewerOptions {
  std::string title = "nimbus";
  int windowWidth = 1280;
  int windowHeight = 720;
  float renderScale = 0.5f;     // full-quality image size relative to the viewport
  float previewScale = 0.35f;   // of that, while moving or editing
  int frames = 0;               // stop after this many UI frames (0: until the window closes)
  std::string screenshot;       // write the last frame's window contents here (PNG)
  std::string script;           // run these commands (see docs/editor.md)
  std::string sceneFile;        // the scene file opened, for saving
  std::string builtinName = "default";  // the built-in scene opened when there is no file
  std::string statsFile;        // write UI statistics (JSON) here at exit
  RenderSettings render;
  bool cancelRefinement = true;  // a change cancels the full-quality frame in progress
  const SceneSchema* schema = nullptr;  // the scene format (the inspector edits through it); null: no inspector
  // Writes an editable actor's eroded voxels to a volume file the scene
  // format loads (the app passes content's NRRD writer); null: not offered.
  std::function<Status(const VolumeGrid& grid, const std::filesystem::path& file)> saveVoxels;
  std::vector<std::string> warnings;  // shown in the playback panel (e.g. where the camera path goes under the ground)
};

// Runs until the window closes (or `frames` frames, or the script's quit).
// Returns 0, or 1 with a message on stderr when no window or OpenGL context
// could be created or a script command failed.
int runViewer(std::unique_ptr<Engine> engine, const ViewerOptions& options);

}  // namespace nimbus
