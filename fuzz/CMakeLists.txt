# libFuzzer harnesses, one per loader (NIMBUS_FUZZ=ON with clang; see
# scripts/fuzz.sh, which builds them with ASan and UBSan, replays the seed
# corpora in fuzz/corpus/<name>/ and fuzzes each for a bounded time).
set(NIMBUS_FUZZERS scene camera_path transfer_function gltf nifti nrrd raw_sidecar height_file vdb bench_run
    accuracy_report)
add_custom_target(fuzzers)
foreach(name IN LISTS NIMBUS_FUZZERS)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE nimbus::content nimbus::perf nimbus::options)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers fuzz_${name})
endforeach()
