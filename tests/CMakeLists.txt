# Test pyramid (docs/testing.md): unit tests per module, analytic tests with
# known answers, brute-force/equivalence tests, golden images, CLI tests.
# Every test has a label and a timeout.
include(GoogleTest)

add_library(nimbus_test_support STATIC support/test_support.cpp)
target_include_directories(nimbus_test_support PUBLIC support)
target_link_libraries(nimbus_test_support PUBLIC nimbus::engine nimbus::content GTest::gtest PRIVATE nimbus::options)
target_compile_definitions(nimbus_test_support PUBLIC
  NIMBUS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  NIMBUS_TEST_OUTPUT_DIR="${PROJECT_BINARY_DIR}/test-output")

# nimbus_test(<name> LABEL <label> TIMEOUT <seconds> SOURCES ...)
function(nimbus_test name)
  cmake_parse_arguments(ARG "" "LABEL;TIMEOUT" "SOURCES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE nimbus_test_support GTest::gtest_main nimbus::options)
  gtest_discover_tests(${name}
    PROPERTIES LABELS ${ARG_LABEL} TIMEOUT ${ARG_TIMEOUT}
    DISCOVERY_TIMEOUT 60 NO_PRETTY_VALUES)
endfunction()

nimbus_test(engine_unit_tests LABEL unit TIMEOUT 60 SOURCES
  unit/test_ecs.cpp
  unit/test_camera_path.cpp
  unit/test_compositor.cpp
  unit/test_json_reader.cpp
  unit/test_scene_file.cpp
  unit/test_gltf.cpp
  unit/test_image.cpp
  unit/test_profiler.cpp
  unit/test_math.cpp)

nimbus_test(render_tests LABEL render TIMEOUT 120 SOURCES
  unit/test_media_render.cpp
  unit/test_determinism.cpp
  unit/test_surfaces.cpp)

nimbus_test(golden_tests LABEL golden TIMEOUT 120 SOURCES
  golden/test_golden.cpp)

# The CLI as users run it: exit statuses, messages, files written.
add_test(NAME cli.commands
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.sh $<TARGET_FILE:nimbus> ${PROJECT_BINARY_DIR}/test-output/cli
          ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.commands PROPERTIES LABELS cli TIMEOUT 180)

# nimbus render under mpirun (2 and 4 ranks on this machine), when the
# build has MPI (apps/nimbus/CMakeLists.txt): the same frames as one
# process, the job's timings, a killed rank and --resume.
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  add_test(NAME cli.mpi
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_mpi.sh $<TARGET_FILE:nimbus> ${MPIEXEC_EXECUTABLE}
            ${PROJECT_BINARY_DIR}/test-output/mpi)
  set_tests_properties(cli.mpi PROPERTIES LABELS mpi TIMEOUT 300)
else()
  message(STATUS "MPI not found: the mpirun test is not registered (scripts/setup.sh installs OpenMPI)")
endif()

# The bad-input table (tests/bad_input/cases.tsv): every hostile input ends
# with its exit status and message, within time and memory limits.
add_test(NAME cli.bad_input
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bad_input/run.sh $<TARGET_FILE:nimbus> ${PROJECT_BINARY_DIR}/test-output/bad_input)
set_tests_properties(cli.bad_input PROPERTIES LABELS cli TIMEOUT 600)

if(NIMBUS_BUILD_EDITOR)
  find_program(XVFB_RUN xvfb-run)
  if(XVFB_RUN)
    add_test(NAME editor.window
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_editor.sh $<TARGET_FILE:nimbus-editor>
              ${PROJECT_BINARY_DIR}/test-output/editor $<TARGET_FILE:nimbus>)
    set_tests_properties(editor.window PROPERTIES LABELS editor TIMEOUT 300)
  else()
    message(WARNING "xvfb-run not found: the editor test is not registered (scripts/setup.sh installs xvfb)")
  endif()
endif()

# media/, volumes/ and clouds/ unit tests, in one executable (link time).
nimbus_test(volumes_unit_tests LABEL unit TIMEOUT 120 SOURCES
  media/test_transfer_function.cpp
  media/test_preintegration.cpp
  media/test_tetrahedra.cpp
  volumes/test_gradients.cpp
  volumes/test_shear_warp.cpp
  volumes/test_visible_iso.cpp
  clouds/test_cloud_lod.cpp)
target_link_libraries(volumes_unit_tests PRIVATE nimbus::volumes nimbus::clouds)
# The volumes' private SIMD helpers (volumes/src/simd.h), tested for the scalar code's bits.
target_include_directories(volumes_unit_tests PRIVATE ${PROJECT_SOURCE_DIR}/volumes/src)

nimbus_test(content_unit_tests LABEL unit TIMEOUT 120 SOURCES
  content/test_volume_loaders.cpp
  content/test_volume_scene.cpp
  content/test_clouds.cpp
  content/test_absent_effects.cpp
  content/test_camera_paths.cpp
  content/test_scene_writer.cpp)
target_link_libraries(content_unit_tests PRIVATE nimbus::volumes nimbus::clouds nimbus::terrain nimbus::nifti ZLIB::ZLIB OpenVDB::openvdb)

nimbus_test(volume_render_tests LABEL render TIMEOUT 300 SOURCES
  volumes/test_volume_render.cpp
  volumes/test_live_edit.cpp
  volumes/test_trle.cpp
  volumes/test_multimodal.cpp
  volumes/test_series_store.cpp)
target_link_libraries(volume_render_tests PRIVATE nimbus::volumes)

nimbus_test(cloud_render_tests LABEL render TIMEOUT 300 SOURCES
  clouds/test_cloud_render.cpp
  volumes/test_media_shadows.cpp
  volumes/test_hard_cases.cpp)
target_link_libraries(cloud_render_tests PRIVATE nimbus::volumes nimbus::clouds)

nimbus_test(terrain_unit_tests LABEL unit TIMEOUT 180 SOURCES
  terrain/test_terrain_lod.cpp
  terrain/test_height_files.cpp)
target_link_libraries(terrain_unit_tests PRIVATE nimbus::terrain PkgConfig::OIIO GDAL::GDAL)

nimbus_test(terrain_render_tests LABEL render TIMEOUT 300 SOURCES
  terrain/test_terrain_render.cpp
  terrain/test_media_overlap.cpp
  terrain/test_light_shafts.cpp
  terrain/test_horizon_shadows.cpp)
target_link_libraries(terrain_render_tests PRIVATE nimbus::terrain nimbus::volumes nimbus::clouds)

nimbus_test(perf_unit_tests LABEL unit TIMEOUT 120 SOURCES
  perf/test_compare.cpp
  perf/test_accuracy.cpp)
target_link_libraries(perf_unit_tests PRIVATE nimbus::perf nimbus::content nimbus::terrain nimbus::volumes nimbus::clouds)

# Its own binary: it replaces operator new to count every allocation.
nimbus_test(allocation_tests LABEL render TIMEOUT 120 SOURCES
  perf/test_frame_allocations.cpp)
target_link_libraries(allocation_tests PRIVATE nimbus::content)

# nimbus's own threaded code on 1, 2 and 4 threads; scripts/tsan.sh builds
# this target alone under ThreadSanitizer.
nimbus_test(thread_tests LABEL unit TIMEOUT 300 SOURCES
  threads/test_threads.cpp)
target_link_libraries(thread_tests PRIVATE nimbus::volumes nimbus::clouds nimbus::terrain)

# The editor's headless parts (no window): the transfer-function model, the
# saved document, the render thread.
if(NIMBUS_BUILD_EDITOR)
  nimbus_test(editor_unit_tests LABEL unit TIMEOUT 180 SOURCES
    editor/test_editor_core.cpp)
  target_link_libraries(editor_unit_tests PRIVATE nimbus::editor nimbus::volumes nimbus::content)
endif()
