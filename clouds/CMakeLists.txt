# nimbus::clouds: cloud fields, their lighting, the octree-tetrahedra C-LOD
# (paper 004) and the cloud medium (projected or ray-cast). Plugs into the
# engine through module.h; depends on engine and media.
add_nimbus_library(clouds
  SOURCES
    src/cloud_field.cpp
    src/cloud_lighting.cpp
    src/cloud_lod.cpp
    src/cloud_medium.cpp
    src/cloud_resources.cpp
    src/module.cpp
  PUBLIC_DEPS nimbus::engine nimbus::media)
