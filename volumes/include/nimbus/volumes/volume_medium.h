// The per-frame proxy of a VolumeActor behind the engine's media interface.
//
// Ray casting in the volume's index space (the actor's transform is affine,
// so the ray parameter stays in metres): samples on a lattice of fixed
// world step from the ray's entry into the grid (clipped by the near plane,
// the surface depth and the cutting planes), trilinear interpolation, and
// per mode:
// - Dvr: one MediumSegment per step from the pre-integration table
//   (s_front, s_back) or post-classification of the front sample; shading
//   multiplies each step's colour by Lambert + Blinn-Phong lighting from the
//   scene's sun and sky with the normal from the chosen gradient estimator.
// - Isosurface / Mixed: every crossing of an iso value inside a step (front
//   excluded, back included, so a value on a lattice point is hit once) is a
//   zero-length layer at its interpolated depth, shaded with the gradient
//   there; Mixed splits the step's DVR segment around it.
// - Mip / Lmip: the maximum (or first local maximum above the threshold)
//   of the lattice samples becomes one layer at its depth, with the TF's
//   colour and opacity there.
// - Bubble: absorption only, tau from kappa * |gradient| per voxel step; with
//   bubbleIsosurface, an opaque shaded layer at the first crossing of
//   isosurfaces[0] ends the ray (000, Sec. 4.5).
// Accelerations, each exact against the plain path (tested): empty-space
// skipping over min/max bricks keyed to the TF (steps wholly inside empty
// bricks are skipped), the interval-coded MIP, early ray termination (its
// error bounded by the termination transmittance). When the renderer says
// the ray meets no other medium, the steps are merged into one segment.
// The `reference` proxy integrates in double precision with 1/8 of the step,
// post-classified, without accelerations: the brute-force reference.
#pragma once

#include <atomic>
#include <memory>

#include "nimbus/engine/frame.h"
#include "nimbus/engine/medium.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/volumes/bricks.h"
#include "nimbus/volumes/compact_voxels.h"
#include "nimbus/volumes/gradients.h"
#include "nimbus/media/preintegration.h"
#include "nimbus/volumes/temporal_buffer.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {

struct VolumeFrameData {
  VolumeActor actor;  // settings (grid and TF pointers included)
  std::shared_ptr<const PreintegrationTable2D> table;
  std::shared_ptr<const GradientVolume> gradients;
  std::shared_ptr<const BrickGrid> bricks;
  std::shared_ptr<const std::vector<uint8_t>> emptyBricks;
  // A static grid's lossless narrow copy (compact_voxels.h); null, or without bytes, for none.
  std::shared_ptr<const CompactVoxels> compact;
  mat4 worldFromIndex{1.0f};
  float stepWorld = 0.0f;     // metres between lattice points
  float unitDistance = 1.0f;  // metres of the TF's unit opacity
  float voxelWorld = 1.0f;    // metres of the smallest voxel edge
  SunLight sun;
  SkyModel sky;
  bool reference = false;
  // A series actor's T-Buffer, kept across frames (null: every pixel is cast).
  std::shared_ptr<TemporalBuffer> temporal;
};

class VolumeMedium final : public Medium {
 public:
  explicit VolumeMedium(VolumeFrameData data);
  std::string_view kind() const override;
  Aabb bounds() const override { return bounds_; }
  void prepare(const CameraView& view, const float* surfaceDepth, const std::shared_ptr<const SunVisibility>& sun) override;
  void segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const override;
  ShadowIdentity shadowIdentity() const override;

  const VolumeFrameData& data() const { return data_; }
  // Samples of the volume taken so far this frame (all threads).
  uint64_t samplesTaken() const { return samples_.total(); }
  // Counter volumes/samples: the samples the rays took (what skipping saves);
  // volumes/lookups: the pre-integration table lookups of the chunked DVR
  // kernel (what skipping the clear steps saves: PreintegrationTable2D::zeroCorner);
  // with a T-Buffer volumes/tbufferReused and volumes/tbufferRecast (pixels).
  void report(Profiler& profiler) const override;
  // What a T-Buffer entry depends on besides the series' frame: the view,
  // the actor's settings and placement, the table, the lights.
  uint64_t temporalKey(const CameraView& view) const;

 private:
  struct Ray3 {
    vec3 o, d;  // index space
  };
  bool clip(const PixelRay& ray, float tMin, float tMax, Ray3& r, float& t0, float& t1) const;
  float value(const vec3& p) const;
  vec3 lighting(const vec3& gradientIndex, const vec3& viewDir, float& specular) const;
  // lighting() of n steps at once (8 at a time, the same operations, so the
  // same bits): gradients in g[0..2], light out in light[0..2], specular
  // in specular; the arrays hold a multiple of 8 entries.
  void lightSteps(int n, const float* const g[3], const vec3& viewDir, float* const light[3], float* specular) const;
  // Shading's gradient at an index-space point: the gradient volume's, or
  // computed from the live data (ShadingGradient); whether there is one.
  vec3 gradientAt(const vec3& p) const;
  bool hasGradient() const;
  // The grid's compact copy when it has one, else null.
  const CompactVoxels* compact() const { return data_.compact && data_.compact->bytesPerVoxel ? data_.compact.get() : nullptr; }
  // Paper 002, Eq. 4: ambient x |g| + direct x max(g . L, 0) where |g| > 0,
  // ambient + direct where it is 0 (the interior, which Eq. 3 left hollow);
  // g is the opacity's forward difference per voxel.
  vec3 paperLight(const vec3& g, const vec3& viewDir) const;
  void nonEmptyIntervals(const Ray3& r, float t0, float t1, std::vector<vec2>& out) const;
  // nonEmptyIntervals one interval at a time, as the march asks for them
  // (a ray that terminates does not walk the bricks beyond).
  struct BrickWalk {
    BrickWalk(const VolumeMedium& m, const Ray3& r, float t0, float t1);
    bool next(vec2& interval);  // false when the ray has no more
    const BrickGrid& b;
    const std::vector<uint8_t>& empty;
    Ray3 r;
    float end, t, pad = 0.0f;
    glm::ivec3 cell{0}, step{0};
    vec3 tNext{0.0f}, tDelta{0.0f};
    int guard = 0;
    int walked = 1;  // the bricks entered so far
    bool done = false;
  };
  // The parts of [t0, t1] (the lattice's origin and end) a DVR march
  // samples: the non-empty bricks' (empty-space skipping) or all of it,
  // within `span` (the T-Buffer's, paper 003's SL2 and SL3; else [t0, t1]).
  void marchIntervals(const Ray3& r, float t0, float t1, const vec2& span, std::vector<vec2>& out) const;
  void marchDvr(const PixelRay& ray, const Ray3& r, float t0, float t1, const vec2& span,
                std::vector<MediumSegment>& out) const;
  // The hot path: DVR with a pre-integration table and no isosurfaces.
  void marchDvrTable(const PixelRay& ray, const Ray3& r, float t0, float t1, const vec2& span,
                     std::vector<MediumSegment>& out) const;
  struct GridVolume;
  // Its shaded steps over `intervals`, the samples and gradients from
  // `volume`: a series read at a later frame (batch rendering).
  template <class Volume>
  void marchDvrTableShadedOn(const Volume& volume, const PixelRay& ray, const Ray3& r, float t0, float t1,
                             const std::vector<vec2>& intervals, std::vector<MediumSegment>& out) const;
  // Batch (paper 003's Simul): the pixel's answers from frame `from` to the
  // series' end, stored ahead in `buffer`.
  bool batchable() const;
  void castAhead(const PixelRay& ray, const Ray3& r, float t0, float t1, uint32_t from, TemporalBuffer& buffer) const;
  // ... 8 steps at a time with AVX2 (same samples, lookups and lighting bit for bit).
  void marchDvrTableSimd(const PixelRay& ray, const Ray3& r, float t0, float t1, const vec2& span, bool shaded,
                         std::vector<MediumSegment>& out) const;
  // The intervals a kernel marches: a list, or a BrickWalk (next() gives
  // them in ray order until it returns false).
  struct IntervalList {
    const std::vector<vec2>& list;
    size_t at = 0;
    bool next(vec2& interval) {
      if (at == list.size()) return false;
      interval = list[at++];
      return true;
    }
  };
  template <bool kShaded, class Volume, class Intervals>
  void marchDvrTableSimdOn(const Volume& volume, const PixelRay& ray, const Ray3& r, float t0, float t1,
                           Intervals& intervals, std::vector<MediumSegment>& out) const;
  void marchMip(const PixelRay& ray, const Ray3& r, float t0, float t1, std::vector<MediumSegment>& out) const;
  void marchReference(const PixelRay& ray, const Ray3& r, float t0, float t1, std::vector<MediumSegment>& out) const;
  MediumSegment isoLayer(const Isosurface& iso, float alpha, float t, const vec3& p, const vec3& viewDir) const;

  VolumeFrameData data_;
  mat4 indexFromWorld_{1.0f};
  mat3 indexFromWorldLinear_{1.0f};
  mat3 normalToWorld_{1.0f};
  Aabb bounds_;
  vec3 cameraIndex_{0.0f};
  vec3 cameraWorld_{0.0f};
  std::vector<vec4> planes_;  // cutting planes in index space: dot(n, p) > w is cut away
  float gradientScale_ = 1.0f;  // see the constructor
  float bubbleKappa_ = 0.0f;  // bubbleOpacity per data unit: kappa / (max - min)
  // MIP: the largest value up to which the transfer function is
  // transparent (every value at or below it classifies to zero opacity;
  // -inf when none does), so that a ray whose bricks stay at or below it
  // shows nothing and a brick that does cannot hold what a ray shows.
  double mipClearUpTo_ = -INFINITY;
  // The table kernels' early termination: the optical depth whose
  // transmittance is the actor's cut, -log(cut) (infinite for no cut).
  double cutDepth_ = INFINITY;
  ShardedCounter samples_;  // added to once per ray
  ShardedCounter lookups_;  // the chunked DVR kernel's, once per ray
  ShardedCounter bricks_;   // bricks entered by the walk of empty-space skipping, once per ray
};

}  // namespace nimbus
