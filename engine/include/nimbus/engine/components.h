// The engine's components: plain data, no behaviour beyond small helpers.
// Subsystems (terrain, volumes) define their own components next to their
// systems; the engine knows nothing of them.
#pragma once

#include <memory>
#include <string>

#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/math.h"
#include "nimbus/engine/mesh.h"

namespace nimbus {

struct Name {
  static constexpr const char* kName = "name";
  std::string value;
};

// Local-to-world placement: world = translate(position) * rotate(rotation) * scale(scale).
struct Transform {
  static constexpr const char* kName = "transform";
  vec3 position{0.0f};
  quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  vec3 scale{1.0f};

  mat4 matrix() const;
};

// Perspective camera looking down its local -Z. The aspect ratio comes from
// the image being rendered. The first entity with Camera and Transform is the
// active camera.
struct Camera {
  static constexpr const char* kName = "camera";
  float verticalFovDegrees = 50.0f;
  float nearPlane = 0.05f;   // metres, measured along the view axis
  float farPlane = 1.0e5f;   // metres, measured along the view axis
};

// A directional light. `direction` points from the scene towards the sun.
// Irradiance on a surface facing the sun is color * intensity.
struct Sun {
  static constexpr const char* kName = "sun";
  vec3 direction = glm::normalize(vec3(0.4f, 0.7f, 0.3f));
  vec3 color{1.0f, 0.96f, 0.9f};
  float intensity = kPi;  // a white Lambert surface facing the sun has radiance 1
  float angularDiameterDegrees = 0.53f;
};

// Analytic sky: a vertical gradient from horizon to zenith above the horizon,
// a ground colour below it, and a glow around the sun. Radiance units.
struct Sky {
  static constexpr const char* kName = "sky";
  vec3 zenithColor{0.20f, 0.38f, 0.80f};
  vec3 horizonColor{0.70f, 0.80f, 0.95f};
  vec3 groundColor{0.25f, 0.23f, 0.20f};
  float intensity = 1.0f;
  float sunGlow = 0.6f;  // strength of the forward-scattering glow around the sun
};

// A surface mesh placed by the entity's Transform.
struct Mesh {
  static constexpr const char* kName = "mesh";
  std::shared_ptr<const MeshAsset> asset;
};

// Drives the entity's Transform (and so a Camera on it) along a path; the
// scene time is the path time.
struct CameraPath {
  static constexpr const char* kName = "cameraPath";
  std::shared_ptr<const CameraPathCurve> curve;
};

// A box of constant extinction and emission: the unit cube [-0.5, 0.5]^3 of
// the entity's local space (so Transform.scale gives its size in metres).
// Emission-absorption model: dL/dt = -sigmaT * L + emission along the ray.
struct HomogeneousMedium {
  static constexpr const char* kName = "homogeneousMedium";
  float sigmaT = 0.1f;           // extinction, per metre
  vec3 emission{0.0f};           // emitted radiance per metre (an optically thick box shows emission / sigmaT)
};

}  // namespace nimbus
