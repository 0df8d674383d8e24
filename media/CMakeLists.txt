# nimbus::media: the machinery that volume actors, clouds and the terrain's
# ground fog share: transfer functions, pre-integration tables (papers 000,
# 001, 004) and projected tetrahedra (paper 004). Depends on engine only.
add_nimbus_library(media
  SOURCES
    src/preintegration.cpp
    src/tetrahedra.cpp
    src/transfer_function.cpp
  PUBLIC_DEPS nimbus::engine)
