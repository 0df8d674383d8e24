# nimbus::editor: the interactive front end (GLFW window, OpenGL only to show
# the CPU-rendered frame, Dear ImGui for the UI). Built when
# NIMBUS_BUILD_EDITOR is on; Mesa's llvmpipe under Xvfb is enough.
add_nimbus_library(editor
  SOURCES
    src/viewer.cpp
  PUBLIC_DEPS nimbus::engine
  PRIVATE_DEPS glfw OpenGL::GL PkgConfig::IMGUI)
