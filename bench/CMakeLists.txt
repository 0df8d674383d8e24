# Google Benchmark targets. Not part of the test suite; run them by hand
# (docs/benchmarks.md). They report ratios and medians, never assertions.
add_executable(nimbus_bench bench_frame.cpp bench_preintegration.cpp bench_volumes.cpp bench_clouds.cpp bench_terrain.cpp
                            bench_terrain_lod.cpp)
target_link_libraries(nimbus_bench PRIVATE nimbus::engine nimbus::volumes nimbus::clouds nimbus::content benchmark::benchmark nimbus::options)
set_target_properties(nimbus_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
