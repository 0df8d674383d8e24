# nimbus::terrain: height fields, C-LOD refinement and geomorphing, the Embree
# tiles of the terrain, fog maps and fog prisms (paper 004 section 6; Roettger
# et al. 1998). Plugs into the engine through module.h (registerTerrainComponents
# and registerTerrainSystems); the fog
# renders through the projected tetrahedra of nimbus::media.
add_nimbus_library(terrain
  SOURCES
    src/fog_medium.cpp
    src/height_field.cpp
    src/horizon_map.cpp
    src/lod_error.cpp
    src/module.cpp
    src/terrain_lod.cpp
  PUBLIC_DEPS nimbus::engine nimbus::media)
