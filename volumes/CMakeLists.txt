# nimbus::volumes: transfer functions and pre-integration tables, tetrahedral
# projection, cloud octree C-LOD, grid-volume renderers. Plugs into the
# engine through registerVolumesModule(); depends on engine only.
add_nimbus_library(volumes
  SOURCES src/module.cpp
  PUBLIC_DEPS nimbus::engine)
