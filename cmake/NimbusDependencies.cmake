# All dependencies come from Debian 12 packages; nothing is downloaded.
# scripts/setup.sh installs them. See docs/architecture.md for who uses what.
find_package(Threads REQUIRED)
find_package(glm REQUIRED)
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(PkgConfig REQUIRED)
# OpenImageIO's CMake config names /usr/include/opencv4 (Debian snag), so use pkg-config.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)

find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
add_library(nimbus_cli11 INTERFACE)
target_include_directories(nimbus_cli11 SYSTEM INTERFACE ${CLI11_INCLUDE_DIR})
add_library(nimbus::cli11 ALIAS nimbus_cli11)

if(NIMBUS_BUILD_EDITOR)
  find_package(glfw3 REQUIRED)
  find_package(OpenGL REQUIRED)
  pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
endif()
if(NIMBUS_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(NIMBUS_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
