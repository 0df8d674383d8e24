// The per-frame proxy of a GroundFog: the frame's fog prisms as tetrahedra
// (world space, in a visibility order) rendered in prepare() by the
// projected tetrahedra of volumes/ (clipped at the surface depth and the
// near plane), answering each pixel with one segment [nearest, farthest
// fragment], as the projected clouds do, where the ray is the fog's alone.
// Where another medium overlaps the fog along the ray (PixelRay::alone is
// false), and for every ray in FogRender::Exact, the ray crosses the same
// tetrahedra exactly (found through a 2D grid over the prisms, built on the
// first such ray of the frame) and gets one segment per tetrahedron. Rays
// that are not the camera's (sun shadows) march the full-resolution layer
// instead, when the frame data carries it. At reduced resolution
// (GroundFog::resolution) the projection is upsampled by depth
// (ProjectionBuffer), and a pixel it cannot answer (a silhouette) crosses
// the tetrahedra too: in the emissive model as well, whose sort-free answer
// differs from the sorted one only where the fog's colour varies.
#pragma once

#include <array>
#include <atomic>
#include <memory>
#include <mutex>
#include <vector>

#include "nimbus/engine/medium.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/media/preintegration.h"
#include "nimbus/media/tetrahedra.h"

namespace nimbus {

// Kept from frame to frame (one frame at a time uses it).
struct FogProjectionStorage {
  ProjectionBuffer buffer;
  ProjectionScratch scratch;
  std::vector<Tetrahedron> tetrahedra;
  TetrahedraRuns runs;  // the tetrahedra built in parallel
};

// The 3 tetrahedra of a fog prism, split so that neighbouring prisms
// conform: each quad face is cut by the diagonal from its lower-numbered
// bottom vertex to the other top vertex (top numbers follow the bottom
// ones), i.e. with bottom a < b < c: (a b c c'), (a b b' c'), (a a' b' c').
// Tetrahedra of zero volume (zero thickness at a vertex) are dropped. With
// `eye` they come back to front (ordered across their shared faces);
// `offset` moves terrain-local metres to world space. s = 1 at the bottom
// and `topScalar` at the top (0: density falls to zero at the top).
// `sun`, when given, is the sunlight at the prism's 6 vertices (bottom
// 0 1 2, then top 0 1 2), else 1.
void fogPrismTetrahedra(const FogPrism& prism, const vec3& offset, float topScalar, const vec3& eyeWorld,
                        std::vector<Tetrahedron>& out, const float* sun = nullptr);

struct FogFrameData {
  std::vector<FogPrism> prisms;  // back to front, terrain-local metres
  vec3 worldOffset{0.0f};        // terrain-local -> world
  float topScalar = 0.0f;
  FogRender render = FogRender::Projected;
  float terminationTransmittance = 0.0f;
  ProjectionResolution resolution = ProjectionResolution::Full;
  vec3 lightScale{1.0f};  // radiance per unit of the table's colour: skyLight + sunLight
  // What of lightScale comes from the sky and what from the unshadowed sun:
  // the sun's part is scaled by the sunlight reaching the fog (sun_visibility.h).
  vec3 skyLight{1.0f}, sunLight{0.0f};
  Aabb bounds;            // world
  std::shared_ptr<const PreintegrationTable3D> table;
  std::shared_ptr<FogProjectionStorage> storage;
  // The full-resolution layer (terrain heights and fog thickness, terrain
  // metres) and the fog's look, for rays that are not the camera's: sun
  // shadows see the layer itself, whatever the view's C-LOD.
  std::shared_ptr<const HeightField> ground, thickness;
  float extinction = 0.0f;
  vec3 bottomColor{1.0f}, topColor{1.0f};
};

class FogMedium final : public Medium {
 public:
  explicit FogMedium(FogFrameData data);
  std::string_view kind() const override {
    return data_.render == FogRender::Emissive ? "groundFogEmissive"
           : data_.render == FogRender::Exact  ? "groundFogExact"
                                               : "groundFogProjected";
  }
  Aabb bounds() const override { return data_.bounds; }
  void prepare(const CameraView& view, const float* surfaceDepth, const std::shared_ptr<const SunVisibility>& sun) override;
  bool receivesSunLight() const override { return glm::dot(data_.sunLight, vec3(1.0f)) > 0.0f; }
  void report(Profiler& profiler) const override;
  void segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const override;

  const ProjectionStats& projectionStats() const { return stats_; }
  const FogFrameData& data() const { return data_; }
  // The frame's tetrahedra, front to back for the eye (what prepare() projects).
  void tetrahedra(const vec3& eyeWorld, std::vector<Tetrahedron>& out) const;
  // Sun shadows from the full-resolution layer: kept between frames while
  // the terrain, its fog and the sun stay.
  ShadowIdentity shadowIdentity() const override;
  // Rays answered by exact crossing so far this frame (the projected mode's
  // overlapping pixels; every pixel in Exact mode).
  uint64_t exactRays() const { return exactRays_.load(std::memory_order_relaxed); }
  // Pixels a reduced-resolution projection could not answer (no coarse
  // pixel saw their surface: silhouettes), crossed exactly instead.
  uint64_t upsampleMisses() const { return upsampleMisses_.load(std::memory_order_relaxed); }
  // Prisms the exact crossings considered this frame (those whose grid
  // cells a ray passes over), and of them those skipped because the ray
  // misses their box.
  uint64_t exactPrisms() const { return exactPrisms_.load(std::memory_order_relaxed); }
  uint64_t exactPrismsSkipped() const { return exactPrismsSkipped_.load(std::memory_order_relaxed); }
  // Whether this frame's sunlight can be shadowed inside the fog (light
  // shafts on and a surface or medium that may stand in the way).
  bool shadowedSun() const { return sun_ != nullptr; }

 private:
  // The prisms binned on a 2D grid over their (x, z) bounds (terrain-local).
  struct Grid {
    vec2 origin{0.0f};
    float cell = 1.0f;
    int nx = 0, nz = 0;
    std::vector<uint32_t> start;   // per cell + 1
    std::vector<uint32_t> prisms;  // prism indices by cell
  };
  const Grid& grid() const;
  void exactSegments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const;
  // Marches the full-resolution layer (steps of half a sample spacing, each
  // homogeneous at its midpoint's density and colour).
  void layerSegments(const Ray& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const;

  // A segment's colour lit by sky and by the share `seen` of the sun.
  vec3 litRadiance(const vec3& tableColor, float seen) const;

  FogFrameData data_;
  std::shared_ptr<const SunVisibility> sun_;  // this frame's, when something may shadow the fog
  ProjectionLight light_;
  std::vector<std::array<float, 6>> prismSun_;  // Coarse light shafts: the sun at each prism's vertices
  mutable std::once_flag gridOnce_;
  mutable Grid grid_;
  mutable std::atomic<uint64_t> exactRays_{0};
  mutable std::atomic<uint64_t> upsampleMisses_{0};
  mutable std::atomic<uint64_t> exactPrisms_{0}, exactPrismsSkipped_{0};
  std::shared_ptr<FogProjectionStorage> storage_;
  ProjectionStats stats_;
  double buildMs_ = 0.0;
};

}  // namespace nimbus
