# nimbus::editor: GLFW + OpenGL + Dear ImGui front end (built when NIMBUS_BUILD_EDITOR).
# Thin for now; the transfer-function editor arrives with the volume actors.
