# nimbus::perf: performance runs on camera paths, their JSON/CSV records,
# the statistics of `nimbus compare` (bootstrap intervals, verdicts) and its
# plot. Depends on engine only (for results and JSON).
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE nimbus_revision OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rev_failed)
if(rev_failed OR NOT nimbus_revision)
  set(nimbus_revision "unknown")
endif()
string(TOUPPER "${CMAKE_BUILD_TYPE}" build_type_upper)
add_nimbus_library(perf
  SOURCES src/accuracy.cpp src/run.cpp
  PUBLIC_DEPS nimbus::engine)
set(NIMBUS_BUILD_COMPILER "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}")
set(NIMBUS_BUILD_FLAGS "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${build_type_upper}} arch=${NIMBUS_ARCH} -ffp-contract=off")
set(NIMBUS_BUILD_REVISION "${nimbus_revision} (at configure time)")
configure_file(src/build_info.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/build_info.h @ONLY)
target_include_directories(nimbus_perf PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
