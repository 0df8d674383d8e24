#include "nimbus/editor/viewer.h"

#include <GLFW/glfw3.h>
#include <imgui.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>

#include <chrono>
#include <cstdio>

#include "nimbus/engine/image.h"

namespace nimbus {

namespace {

struct UiState {
  double time = 0.0;
  bool playing = true;
  float speed = 1.0f;
  float renderScale = 0.5f;
  bool shadows = true;
};

void errorCallback(int code, const char* message) { std::fprintf(stderr, "nimbus-editor: GLFW error %d: %s\n", code, message); }

}  // namespace

int runViewer(Engine& engine, const ViewerOptions& options) {
  glfwSetErrorCallback(errorCallback);
  if (!glfwInit()) {
    std::fprintf(stderr, "nimbus-editor: cannot initialise GLFW (no display? try xvfb-run)\n");
    return 1;
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  GLFWwindow* window = glfwCreateWindow(options.windowWidth, options.windowHeight, options.title.c_str(), nullptr, nullptr);
  if (!window) {
    std::fprintf(stderr, "nimbus-editor: cannot create an OpenGL 3.3 window\n");
    glfwTerminate();
    return 1;
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(0);
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini beside the user's files
  ImGui_ImplGlfw_InitForOpenGL(window, true);
  ImGui_ImplOpenGL3_Init("#version 330");

  GLuint texture = 0;
  glGenTextures(1, &texture);
  glBindTexture(GL_TEXTURE_2D, texture);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);

  UiState ui;
  ui.renderScale = options.renderScale;
  ui.shadows = options.render.shadows;
  ui.time = engine.pathStart();
  UiState pending = ui;
  RenderSettings settings = options.render;
  auto renderer = std::make_unique<Renderer>(settings);
  Profiler profiler;
  FrameImage image;
  uint64_t frameIndex = 0;
  auto last = std::chrono::steady_clock::now();
  int exitCode = 0;

  while (!glfwWindowShouldClose(window)) {
    // Input.
    glfwPollEvents();
    const auto now = std::chrono::steady_clock::now();
    const double dt = std::chrono::duration<double>(now - last).count();
    last = now;

    // Apply the edits of the previous frame's UI, between frames.
    if (pending.shadows != ui.shadows) {
      settings.shadows = pending.shadows;
      renderer = std::make_unique<Renderer>(settings);
    }
    ui = pending;
    if (ui.playing) {
      ui.time += dt * ui.speed;
      if (engine.pathEnd() > engine.pathStart() && ui.time > engine.pathEnd()) ui.time = engine.pathStart();
    }
    pending.time = ui.time;

    // Update, extract, render.
    int fbw = 0, fbh = 0;
    glfwGetFramebufferSize(window, &fbw, &fbh);
    const int w = std::max(8, int(float(fbw) * ui.renderScale)), h = std::max(8, int(float(fbh) * ui.renderScale));
    profiler.beginFrame(frameIndex, ui.time);
    const FrameTime ft{frameIndex, ui.time, dt};
    engine.update(ft, profiler);
    engine.prepareView(ft, w, h, profiler);
    FrameDescription frame = engine.extract(ft, w, h, profiler);
    const Status rendered = renderer->render(frame, image, profiler);
    profiler.endFrame();
    if (!rendered) {
      std::fprintf(stderr, "nimbus-editor: %s\n", rendered.error().format().c_str());
      exitCode = 1;
      break;
    }
    const std::vector<uint8_t> rgb = toneMap(image);
    glBindTexture(GL_TEXTURE_2D, texture);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, image.width, image.height, 0, GL_RGB, GL_UNSIGNED_BYTE, rgb.data());

    // UI.
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    ImGui::SetNextWindowPos(ImVec2(0, 0));
    ImGui::SetNextWindowSize(ImVec2(float(fbw), float(fbh)));
    ImGui::Begin("frame", nullptr,
                 ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoBackground | ImGuiWindowFlags_NoBringToFrontOnFocus |
                     ImGuiWindowFlags_NoInputs);
    ImGui::SetCursorPos(ImVec2(0, 0));
    ImGui::Image(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(texture)), ImVec2(float(fbw), float(fbh)));
    ImGui::End();

    ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
    ImGui::SetNextWindowSize(ImVec2(380, 330), ImGuiCond_FirstUseEver);
    ImGui::Begin("nimbus");
    ImGui::Text("%dx%d, %d threads", w, h, renderer->threadCount());
    float t = float(pending.time);
    if (ImGui::SliderFloat("time (s)", &t, float(engine.pathStart()), float(std::max(engine.pathEnd(), engine.pathStart() + 1e-3))))
      pending.time = t;
    ImGui::Checkbox("play", &pending.playing);
    ImGui::SameLine();
    ImGui::SliderFloat("speed", &pending.speed, 0.05f, 4.0f);
    ImGui::SliderFloat("resolution scale", &pending.renderScale, 0.1f, 1.0f);
    ImGui::Checkbox("sun shadows", &pending.shadows);
    for (const std::string& warning : options.warnings)
      ImGui::TextColored(ImVec4(1.0f, 0.75f, 0.2f, 1.0f), "warning: %s", warning.c_str());
    if (frame.insideSolid.present)
      ImGui::TextColored(ImVec4(1.0f, 0.4f, 0.3f, 1.0f), "camera inside %s: showing its colour", frame.insideSolid.what.c_str());
    if (ImGui::BeginTable("passes", 2, ImGuiTableFlags_RowBg | ImGuiTableFlags_Borders)) {
      for (const ProfileEntry& e : profiler.lastFrame()->entries) {
        ImGui::TableNextRow();
        ImGui::TableNextColumn();
        ImGui::TextUnformatted(e.name.c_str());
        ImGui::TableNextColumn();
        if (e.ran)
          ImGui::Text("%8.2f ms%s", e.milliseconds, e.cpuTime ? " cpu" : "");
        else
          ImGui::TextUnformatted("not run");
      }
      ImGui::EndTable();
    }
    ImGui::End();
    ImGui::Render();

    // Present.
    glViewport(0, 0, fbw, fbh);
    glClearColor(0, 0, 0, 1);
    glClear(GL_COLOR_BUFFER_BIT);
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    ++frameIndex;
    const bool lastFrame = options.frames > 0 && frameIndex >= uint64_t(options.frames);
    if (lastFrame && !options.screenshot.empty()) {
      Rgb8Image shot{fbw, fbh, std::vector<uint8_t>(size_t(fbw) * size_t(fbh) * 3)};
      std::vector<uint8_t> flipped(shot.pixels.size());
      glPixelStorei(GL_PACK_ALIGNMENT, 1);
      glReadBuffer(GL_BACK);
      glReadPixels(0, 0, fbw, fbh, GL_RGB, GL_UNSIGNED_BYTE, flipped.data());
      for (int y = 0; y < fbh; ++y)  // OpenGL rows go bottom-up
        std::copy_n(&flipped[size_t(fbh - 1 - y) * size_t(fbw) * 3], size_t(fbw) * 3, &shot.pixels[size_t(y) * size_t(fbw) * 3]);
      const Status s = writeRgb8(options.screenshot, shot);
      if (!s) {
        std::fprintf(stderr, "nimbus-editor: %s\n", s.error().format().c_str());
        exitCode = 1;
      }
    }
    glfwSwapBuffers(window);
    if (lastFrame) break;
  }

  glDeleteTextures(1, &texture);
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(window);
  glfwTerminate();
  return exitCode;
}

}  // namespace nimbus
