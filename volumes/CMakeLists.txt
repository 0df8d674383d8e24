# nimbus::volumes: transfer functions and pre-integration tables, volume
# grids and their renderers (volume actors), later clouds. Plugs into the
# engine through the functions in module.h; depends on engine only.
add_nimbus_library(volumes
  SOURCES
    src/bricks.cpp
    src/cloud_field.cpp
    src/cloud_lighting.cpp
    src/cloud_lod.cpp
    src/cloud_medium.cpp
    src/gradients.cpp
    src/module.cpp
    src/preintegration.cpp
    src/shear_warp.cpp
    src/tetrahedra.cpp
    src/preview_medium.cpp
    src/transfer_function.cpp
    src/visible_iso.cpp
    src/volume_grid.cpp
    src/volume_medium.cpp
    src/volume_resources.cpp
  PUBLIC_DEPS nimbus::engine
  PRIVATE_DEPS TBB::tbb)
