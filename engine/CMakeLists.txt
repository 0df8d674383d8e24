# nimbus::engine: ECS, math, camera and paths, frame loop, profiler, opaque
# surfaces (Embree), the media interface and compositor, image output, scene
# and glTF files. Knows nothing of terrain or volumes.
add_nimbus_library(engine
  SOURCES
    src/camera_path.cpp
    src/check.cpp
    src/components.cpp
    src/compositor.cpp
    src/ecs.cpp
    src/embree_surfaces.cpp
    src/frame_sun_visibility.cpp
    src/engine.cpp
    src/gltf.cpp
    src/homogeneous_medium.cpp
    src/image.cpp
    src/atomic_file.cpp
    src/input_file.cpp
    src/json_reader.cpp
    src/memory_budget.cpp
    src/log.cpp
    src/math.cpp
    src/medium.cpp
    src/media_shadows.cpp
    src/mesh.cpp
    src/primitives.cpp
    src/profiler.cpp
    src/renderer.cpp
    src/result.cpp
    src/scene_file.cpp
    src/sky.cpp
    src/systems.cpp
    src/view.cpp
  PUBLIC_DEPS glm::glm nlohmann_json::nlohmann_json TBB::tbb Threads::Threads
  PRIVATE_DEPS embree TinyGLTF::TinyGLTF PkgConfig::OIIO)
# parallel.h's backend is part of the interface: every target that includes
# it must agree, so the choice travels with nimbus::engine.
if(NIMBUS_SANITIZE_THREAD)
  target_compile_definitions(nimbus_engine PUBLIC NIMBUS_PARALLEL_STD_THREADS)
endif()
