# The `nimbus` command-line front end.
add_executable(nimbus
  main.cpp
  scene_loading.cpp
  progress.cpp
  command_render.cpp
  command_info.cpp
  command_bench.cpp
  command_accuracy.cpp
  command_merge_timings.cpp
  frame_selection.cpp
  accuracy_support.cpp
  video.cpp)
target_link_libraries(nimbus PRIVATE nimbus::engine nimbus::terrain nimbus::volumes nimbus::clouds nimbus::content nimbus::perf
                      nimbus::cli11 nimbus::options PkgConfig::FFMPEG)
set_target_properties(nimbus PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
