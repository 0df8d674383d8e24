// The interactive viewer: renders the engine's scene on the CPU each frame
// and shows it with Dear ImGui panels (playback along the camera path,
// resolution scale, per-pass timings). The loop runs the named phases
// input -> UI -> apply edits -> update -> view -> extract -> render -> present, so
// the UI changes the world only between frames.
#pragma once

#include <string>
#include <vector>

#include "nimbus/engine/engine.h"
#include "nimbus/engine/renderer.h"

namespace nimbus {

struct ViewerOptions {
  std::string title = "nimbus";
  int windowWidth = 1280;
  int windowHeight = 720;
  float renderScale = 0.5f;     // rendered image size relative to the window
  int frames = 0;               // stop after this many frames (0: until the window closes)
  std::string screenshot;       // write the last frame's window contents here (PNG)
  RenderSettings render;
  std::vector<std::string> warnings;  // shown in the playback panel (e.g. where the camera path goes under the ground)
};

// Runs until the window closes (or `frames` frames). Returns 0, or 1 with a
// message on stderr when no window or OpenGL context could be created.
int runViewer(Engine& engine, const ViewerOptions& options);

}  // namespace nimbus
