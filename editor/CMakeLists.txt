# nimbus::editor: the interactive front end (GLFW window, OpenGL only to show
# the CPU-rendered frame, Dear ImGui for the UI), and its headless parts
# (the render thread, the transfer-function model, the saved document),
# which the unit tests use without a window. Built when NIMBUS_BUILD_EDITOR
# is on; Mesa's llvmpipe under Xvfb is enough.
add_nimbus_library(editor
  SOURCES
    src/document.cpp
    src/render_service.cpp
    src/tf_edit.cpp
    src/viewer.cpp
  PUBLIC_DEPS nimbus::engine nimbus::media nimbus::volumes nimbus::clouds
  PRIVATE_DEPS glfw OpenGL::GL PkgConfig::IMGUI)
