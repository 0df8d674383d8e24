# All dependencies come from Debian 12 packages; nothing is downloaded.
# scripts/setup.sh installs them. See docs/architecture.md for who uses what.
find_package(Threads REQUIRED)
find_package(glm REQUIRED)
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(ZLIB REQUIRED)
# Debian 12's NIFTIConfig.cmake points at /usr/lib/libznz.so.3.0.0, which the
# package installs under /usr/lib/<triplet>/: CMake refuses the targets. Find
# the library and header ourselves and make the target the package meant.
find_library(NIFTIIO_LIBRARY niftiio REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
find_path(NIFTI_INCLUDE_DIR nifti1_io.h PATH_SUFFIXES nifti REQUIRED)
add_library(nimbus_nifti INTERFACE)
target_include_directories(nimbus_nifti SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(nimbus_nifti INTERFACE ${NIFTIIO_LIBRARY} ${ZNZ_LIBRARY} ZLIB::ZLIB m)
add_library(nimbus::nifti ALIAS nimbus_nifti)
# OpenVDB (cloud import): libopenvdb-dev ships a FindOpenVDB.cmake module
# rather than a config; it needs Boost.Iostreams (libboost-iostreams-dev).
find_path(NIMBUS_OPENVDB_MODULE_DIR FindOpenVDB.cmake
          PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB /usr/lib/cmake/OpenVDB REQUIRED)
list(APPEND CMAKE_MODULE_PATH ${NIMBUS_OPENVDB_MODULE_DIR})
find_package(OpenVDB REQUIRED COMPONENTS openvdb)
find_package(PkgConfig REQUIRED)
# OpenImageIO's CMake config names /usr/include/opencv4 (Debian snag), so use pkg-config.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
# GDAL 3.6 (libgdal-dev): DEMs (GeoTIFF with georeferencing and nodata,
# ESRI ASCII grids, ...) for the terrain.
find_package(GDAL CONFIG REQUIRED)
# FFmpeg 5.1 (libavcodec-dev, libavformat-dev, libavutil-dev, libswscale-dev):
# `render --video` encodes the frames.
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil libswscale)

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
