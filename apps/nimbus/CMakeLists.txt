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
  mpi_support.cpp
  accuracy_support.cpp
  video.cpp)
target_link_libraries(nimbus PRIVATE nimbus::engine nimbus::terrain nimbus::volumes nimbus::clouds nimbus::content nimbus::perf
                      nimbus::cli11 nimbus::options PkgConfig::FFMPEG)
set_target_properties(nimbus PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
# MPI (OpenMPI from Debian) when installed: `nimbus render` under mpirun
# (mpi_support.h). Without it the build is the same, one process a run.
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND)
  target_link_libraries(nimbus PRIVATE MPI::MPI_CXX)
  target_compile_definitions(nimbus PRIVATE NIMBUS_HAVE_MPI=1)
  message(STATUS "nimbus: MPI found (${MPI_CXX_LIBRARY_VERSION_STRING}): render runs under mpirun")
else()
  message(STATUS "nimbus: MPI not found: render runs one process a run")
endif()
