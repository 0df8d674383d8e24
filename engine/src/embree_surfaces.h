// Embree side of the surface pass (private: Embree types stay in src/).
//
// One Embree scene per TriangleMesh (its BVH is built once, on first use,
// and kept while the mesh is drawn), and a top-level scene of instances
// rebuilt each frame from the frame's MeshDraws (cheap: one instance per
// placed mesh). Follows Embree's create, set, commit, query order.
#pragma once

#include <embree3/rtcore.h>

#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "nimbus/engine/frame.h"
#include "nimbus/engine/profiler.h"

namespace nimbus {

struct SurfaceInstance {
  const TriangleMesh* mesh = nullptr;
  const Material* material = nullptr;
  mat4 toWorld{1.0f};
  mat3 normalToWorld{1.0f};  // inverse transpose of toWorld's linear part
};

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
  // By instance id (hit.instID[0]).
  const SurfaceInstance& instance(unsigned id) const { return instances_[id]; }

 private:
  struct CachedMesh {
    RTCScene scene = nullptr;
    std::shared_ptr<const MeshAsset> keepAlive;
    uint64_t lastUsed = 0;
  };
  RTCScene meshScene(const std::shared_ptr<const MeshAsset>& asset, const TriangleMesh& mesh, Profiler& profiler);

  RTCDevice device_ = nullptr;
  RTCScene top_ = nullptr;
  std::unordered_map<const TriangleMesh*, CachedMesh> cache_;
  std::vector<SurfaceInstance> instances_;
  uint64_t frameCounter_ = 0;
};

}  // namespace nimbus
