# Interface targets carrying warnings, sanitizers and the target architecture.
# Every nimbus target links nimbus::options privately.
add_library(nimbus_options INTERFACE)
add_library(nimbus::options ALIAS nimbus_options)
target_compile_options(nimbus_options INTERFACE -Wall -Wextra -Wpedantic -Wno-missing-field-initializers)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(nimbus_options INTERFACE -Wshadow=local)
endif()
if(NIMBUS_WERROR)
  target_compile_options(nimbus_options INTERFACE -Werror)
endif()
if(NIMBUS_ARCH)
  target_compile_options(nimbus_options INTERFACE -march=${NIMBUS_ARCH})
endif()
# Same bits on every build of the same source: no FMA contraction chosen by the
# optimiser behind our back (results must not depend on inlining decisions).
target_compile_options(nimbus_options INTERFACE -ffp-contract=off)
if(NIMBUS_SANITIZE)
  target_compile_options(nimbus_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(nimbus_options INTERFACE -fsanitize=address,undefined)
endif()
# ThreadSanitizer (scripts/tsan.sh): parallel.h then runs loops on
# std::threads, whose synchronisation TSan sees (oneTBB's it cannot).
if(NIMBUS_SANITIZE_THREAD)
  if(NIMBUS_SANITIZE)
    message(FATAL_ERROR "NIMBUS_SANITIZE (address) and NIMBUS_SANITIZE_THREAD cannot be combined")
  endif()
  target_compile_options(nimbus_options INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  target_link_options(nimbus_options INTERFACE -fsanitize=thread)
endif()
# libFuzzer (clang): every library gets coverage instrumentation; the
# fuzzers in fuzz/ link the fuzzer's main.
if(NIMBUS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "NIMBUS_FUZZ needs clang (scripts/fuzz.sh configures clang++-14)")
  endif()
  target_compile_options(nimbus_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

# add_nimbus_library(<name> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# One library per subsystem folder: public headers in include/, code in src/.
function(add_nimbus_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(nimbus_${name} STATIC ${ARG_SOURCES})
  add_library(nimbus::${name} ALIAS nimbus_${name})
  target_include_directories(nimbus_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                             PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(nimbus_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE nimbus::options ${ARG_PRIVATE_DEPS})
endfunction()
