# nimbus::content: procedural generators, built-in and named test scenes,
# embedded assets (later: volume and height-map loaders).
set(embedded_box ${CMAKE_CURRENT_BINARY_DIR}/embedded_box_textured.cpp)
add_custom_command(
  OUTPUT ${embedded_box}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/assets/BoxTextured.gltf -DOUTPUT=${embedded_box}
          -DSYMBOL=kBoxTexturedGltf -P ${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/assets/BoxTextured.gltf ${PROJECT_SOURCE_DIR}/cmake/EmbedFile.cmake
  COMMENT "Embedding BoxTextured.gltf")

add_nimbus_library(content
  SOURCES
    src/builtin_scenes.cpp
    src/clouds.cpp
    src/cloud_vdb.cpp
    src/engine_setup.cpp
    src/noise.cpp
    src/path_check.cpp
    src/phantoms.cpp
    src/procedural_ground.cpp
    src/knobs.cpp
    src/terrain_sources.cpp
    src/test_scenes.cpp
    src/volume_loaders.cpp
    ${embedded_box}
  PUBLIC_DEPS nimbus::engine nimbus::terrain nimbus::volumes nimbus::clouds
  PRIVATE_DEPS nimbus::nifti ZLIB::ZLIB OpenVDB::openvdb PkgConfig::OIIO GDAL::GDAL)
