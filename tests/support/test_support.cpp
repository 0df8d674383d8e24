#include "test_support.h"

#include <fstream>
#include <iterator>

#include <gtest/gtest.h>

namespace nimbus::test {

std::filesystem::path sourceDir() { return NIMBUS_SOURCE_DIR; }

std::filesystem::path outputDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(NIMBUS_TEST_OUTPUT_DIR) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::filesystem::path assetPath(const std::string& file) { return sourceDir() / "content" / "assets" / file; }

double counter(const Profiler& profile, const std::string& name) {
  const FrameProfile* f = profile.lastFrame();
  return f ? f->counter(name) : 0.0;
}

Sky addConstantSky(Registry& registry, const vec3& radiance) {
  Sky sky;
  sky.zenithColor = sky.horizonColor = sky.groundColor = radiance;
  sky.sunGlow = 0.0f;
  registry.emplace<Sky>(registry.create(), sky);
  return sky;
}

FrameImage renderFrame(Engine& engine, int width, int height, double time, const RenderSettings& settings,
                       Profiler* profile) {
  Profiler local;
  Profiler& profiler = profile ? *profile : local;
  profiler.beginFrame(0, time);
  const FrameTime ft{0, time, 0.0};
  engine.update(ft, profiler);
  engine.prepareView(ft, width, height, profiler);
  FrameDescription frame = engine.extract(ft, width, height, profiler);
  Renderer renderer(settings);
  FrameImage image;
  const Status s = renderer.render(frame, image, profiler);
  profiler.endFrame();
  EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().format());
  return image;
}

void writeFile(const std::filesystem::path& file, const std::string& text) {
  std::filesystem::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  out << text;
}

std::string readFile(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace nimbus::test
