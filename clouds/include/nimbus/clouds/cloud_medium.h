// The per-frame proxy of a Cloud: the frame's C-LOD mesh (a snapshot) and
// its rendering (cloud.h). Projected mode rasterises the mesh's
// tetrahedra in prepare() (clipped at the surface depth and the near plane)
// and answers each pixel with one segment [nearest, farthest fragment]
// where the ray is the cloud's alone, and where another medium overlaps it
// along the ray (PixelRay::alone false) crosses the mesh as ray mode does;
// ray mode walks the mesh along each pixel's ray and returns one segment
// per tetrahedron crossed (merged when the ray is the cloud's alone);
// reference mode does the same on the full-resolution lattice. At reduced
// resolution (Cloud::resolution) the projection is upsampled by depth
// (ProjectionBuffer), and a pixel it cannot answer (a silhouette) crosses
// the mesh as overlaps do.
#pragma once

#include <atomic>
#include <memory>

#include "nimbus/engine/frame.h"
#include "nimbus/engine/medium.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/media/preintegration.h"
#include "nimbus/media/tetrahedra.h"

namespace nimbus {

// Storage of the projected mode kept from frame to frame (the per-pixel
// buffer, the tetrahedra and the rasteriser's scratch): allocated once, not
// every frame. One frame at a time uses it.
struct CloudProjectionStorage {
  ProjectionBuffer buffer;
  ProjectionScratch scratch;
  std::vector<Tetrahedron> tetrahedra;
  TetrahedraRuns runs;  // the tetrahedra built in parallel
};

struct CloudFrameData {
  std::shared_ptr<const CloudMesh> mesh;  // the view's (null in reference mode)
  std::shared_ptr<const CloudField> field;  // for the reference mode
  std::shared_ptr<const PreintegrationTable3D> table;
  mat4 worldFromIndex{1.0f};
  CloudRenderMode mode = CloudRenderMode::Projected;
  bool zeroOpacityTest = true;  // skip tetrahedra (and lattice cells) with k = 0 at every vertex
  float terminationTransmittance = 0.0f;
  ProjectionResolution resolution = ProjectionResolution::Full;  // of the projection
  float zeroDensity = 0.0f;   // f0
  float densityScale = 1.0f;  // 1 / (f_max - f0)
  vec3 lightScale{1.0f};      // radiance per unit of the table's colour (the sun)
  float ambient = 0.3f;       // the share of g that does not depend on the sun (Cloud::ambient)
  std::shared_ptr<CloudProjectionStorage> storage;  // null: the medium makes its own
};

class CloudMedium final : public Medium {
 public:
  explicit CloudMedium(CloudFrameData data);
  std::string_view kind() const override;
  Aabb bounds() const override { return bounds_; }
  // Where surfaces or other media may stand between the cloud and the sun
  // (sun_visibility.h), the light g of the mesh's vertices (projected) or of
  // the cells' corners (ray and reference modes) becomes
  // ambient + (g - ambient) x visibility.
  void prepare(const CameraView& view, const float* surfaceDepth, const std::shared_ptr<const SunVisibility>& sun) override;
  bool receivesSunLight() const override { return true; }
  void report(Profiler& profiler) const override;
  void segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const override;
  // Rays that are not the camera's (sun shadows) cross the full-resolution
  // lattice: the truth, and the same whatever the view's C-LOD, so the
  // sun-space map is kept while the cloud and the sun stay.
  ShadowIdentity shadowIdentity() const override;

  // The frame's tetrahedra in world space, back to front for `eyeWorld`.
  void tetrahedra(const vec3& eyeWorld, std::vector<Tetrahedron>& out) const;
  const CloudFrameData& data() const { return data_; }
  const ProjectionStats& projectionStats() const { return stats_; }
  // Rays of the projected mode answered by crossing the mesh (overlaps) this frame.
  uint64_t exactRays() const { return exactRays_.load(std::memory_order_relaxed); }
  // Pixels a reduced-resolution projection could not answer (no coarse
  // pixel saw their surface: silhouettes), crossed exactly instead.
  uint64_t upsampleMisses() const { return upsampleMisses_.load(std::memory_order_relaxed); }

 private:
  // The frame's tetrahedra, built in parallel: back to front, or front to
  // back (the whole sequence reversed).
  void gatherTetrahedra(const vec3& eyeWorld, bool frontToBack, std::vector<Tetrahedron>& out) const;
  // One leaf's (up to) 5 tetrahedra, back to front for `eye` (index space).
  void leafTetrahedra(const CloudLeaf& leaf, const vec3& eye, std::vector<Tetrahedron>& out) const;
  float k(float density) const { return std::max(density - data_.zeroDensity, 0.0f) * data_.densityScale; }
  // The light at a cell's 8 corners (index space) with this frame's sunlight.
  void shadeCorners(const glm::ivec3& mn, int size, const float in[8], float out[8]) const;
  // One leaf (or lattice cell) crossed by the ray: its tetrahedra's segments.
  template <class Emit>
  void crossCell(const glm::ivec3& mn, int size, int parity, const float* f, const float* g, const vec3& o,
                 const vec3& d, float t0, float t1, Emit&& emit) const;

  CloudFrameData data_;
  mat4 indexFromWorld_{1.0f};
  Aabb bounds_;
  std::shared_ptr<CloudProjectionStorage> storage_;
  std::shared_ptr<const SunVisibility> sun_;  // this frame's, when something may shadow the cloud
  ProjectionStats stats_;
  double sunMs_ = 0.0;
  mutable std::atomic<uint64_t> exactRays_{0};
  mutable std::atomic<uint64_t> upsampleMisses_{0};
};

}  // namespace nimbus
