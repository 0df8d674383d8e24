// Embree side of the surface pass (private: Embree types stay in src/).
//
// One Embree scene per TriangleMesh (its BVH is built once, on first use,
// and kept in a DerivedCache, keyed by the mesh and owned by its asset,
// while the mesh is drawn: dropped after a frame that did not draw it),
// and a top-level scene of instances
// rebuilt each frame from the frame's MeshDraws (cheap: one instance per
// placed mesh). Where some draws carry a SunHorizon (sun_horizon.h), a
// second top-level scene holds the others: the shadow rays of points on a
// horizon's draws are traced against it. Follows Embree's create, set,
// commit, query order.
#pragma once

#include <embree3/rtcore.h>

#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "nimbus/engine/derived_cache.h"
#include "nimbus/engine/frame.h"
#include "nimbus/engine/profiler.h"

namespace nimbus {

struct SurfaceInstance {
  const TriangleMesh* mesh = nullptr;
  const Material* material = nullptr;
  mat4 toWorld{1.0f};
  mat3 normalToWorld{1.0f};  // inverse transpose of toWorld's linear part
  uint32_t entity = 0;       // MeshDraw::entity (picking)
  // MeshDraw::sunHorizon when it was made for the frame's sun, else null.
  const SunHorizon* sunHorizon = nullptr;
};

// Whether anything in `scene` lies on the ray origin + t dir, t in (tnear, inf).
bool occluded(RTCScene scene, const vec3& origin, const vec3& dir, float tnear);

class EmbreeSurfaces {
 public:
  explicit EmbreeSurfaces(int threads);
  ~EmbreeSurfaces();
  EmbreeSurfaces(const EmbreeSurfaces&) = delete;
  EmbreeSurfaces& operator=(const EmbreeSurfaces&) = delete;

  // Builds what is missing and the top-level scene for this frame.
  void commit(const FrameDescription& frame, Profiler& profiler);

  RTCScene scene() const { return top_; }
  bool empty() const { return instances_.empty(); }
  // What the shadow rays of a point on `instance` are traced against: the
  // draws without a horizon if it has one, else everything. Null when that
  // is nothing (no ray is needed).
  RTCScene shadowScene(const SurfaceInstance& instance) const {
    return instance.sunHorizon ? shadowTop_ : top_;
  }
  // By instance id (hit.instID[0]).
  const SurfaceInstance& instance(unsigned id) const { return instances_[id]; }

 private:
  // A mesh's BVH (released with the entry).
  struct MeshScene {
    RTCScene scene = nullptr;
    explicit MeshScene(RTCScene s) : scene(s) {}
    ~MeshScene() { rtcReleaseScene(scene); }
    MeshScene(const MeshScene&) = delete;
    MeshScene& operator=(const MeshScene&) = delete;
  };
  // The BVHs of the frame's meshes that have none yet, built in parallel.
  void buildMissing(const FrameDescription& frame, Profiler& profiler);

  RTCDevice device_ = nullptr;
  RTCScene top_ = nullptr;
  RTCScene shadowTop_ = nullptr;  // the draws without a horizon; null when there are none
  // Declared after the device: its scenes are released before it.
  DerivedCache<const TriangleMesh*> cache_;
  std::vector<SurfaceInstance> instances_;
};

}  // namespace nimbus
