// Shared helpers for the test executables.
#pragma once

#include <filesystem>
#include <string>

#include "nimbus/engine/components.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/image.h"
#include "nimbus/engine/renderer.h"

namespace nimbus::test {

std::filesystem::path sourceDir();
// A fresh folder under the build tree for this test's files.
std::filesystem::path outputDir(const std::string& name);
std::filesystem::path assetPath(const std::string& file);  // content/assets/<file>

// Renders one frame of `engine` at scene time `time`; `profile`, when
// given, receives the frame's entries and counters (the work done).
FrameImage renderFrame(Engine& engine, int width, int height, double time, const RenderSettings& settings = {},
                       Profiler* profile = nullptr);
// A counter of the profile's last frame (0 when absent).
double counter(const Profiler& profile, const std::string& name);
// A sky entity of one radiance in every direction, without the sun's glow
// (the test scenes' constant ambient light); returns its component.
Sky addConstantSky(Registry& registry, const vec3& radiance);

// Writes `text` to a file.
void writeFile(const std::filesystem::path& file, const std::string& text);
// The bytes of a file ("" when it cannot be read).
std::string readFile(const std::filesystem::path& file);

}  // namespace nimbus::test
