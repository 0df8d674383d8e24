# nimbus::volumes: volume grids and the renderers of volume actors (papers
# 000 and 001: DVR, isosurfaces, MIP, shear-warp and visible-iso previews),
# with their derived data. Plugs into the engine through module.h; depends
# on engine and media.
add_nimbus_library(volumes
  SOURCES
    src/bricks.cpp
    src/compact_voxels.cpp
    src/erosion.cpp
    src/gradients.cpp
    src/module.cpp
    src/preview_medium.cpp
    src/shear_warp.cpp
    src/temporal_buffer.cpp
    src/trle.cpp
    src/series_store.cpp
    src/visible_iso.cpp
    src/volume_grid.cpp
    src/volume_medium.cpp
    src/volume_resources.cpp
  PUBLIC_DEPS nimbus::engine nimbus::media)
