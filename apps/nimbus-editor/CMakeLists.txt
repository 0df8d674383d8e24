# `nimbus-editor`: the interactive viewer (and, with the volume actors, the
# transfer-function editor).
add_executable(nimbus-editor main.cpp ../nimbus/scene_loading.cpp)
target_include_directories(nimbus-editor PRIVATE ../nimbus)
target_link_libraries(nimbus-editor PRIVATE nimbus::editor nimbus::engine nimbus::terrain nimbus::volumes nimbus::clouds
                      nimbus::content nimbus::cli11 nimbus::options)
set_target_properties(nimbus-editor PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
