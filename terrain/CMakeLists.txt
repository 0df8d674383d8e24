# nimbus::terrain: height fields, C-LOD refinement and geomorphing, fog map
# and prisms (paper 004 section 6). Plugs into the engine through
# registerTerrainModule(); depends on engine only.
add_nimbus_library(terrain
  SOURCES src/module.cpp
  PUBLIC_DEPS nimbus::engine)
