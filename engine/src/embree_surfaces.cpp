#include "embree_surfaces.h"

#include <algorithm>
#include <chrono>
#include <cstring>

#include "nimbus/engine/check.h"
#include "nimbus/engine/log.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

bool occluded(RTCScene scene, const vec3& origin, const vec3& dir, float tnear) {
  RTCRay ray;
  ray.org_x = origin.x;
  ray.org_y = origin.y;
  ray.org_z = origin.z;
  ray.dir_x = dir.x;
  ray.dir_y = dir.y;
  ray.dir_z = dir.z;
  ray.tnear = tnear;
  ray.tfar = kInfinity;
  ray.time = 0.0f;
  ray.mask = 0xffffffffu;
  ray.id = 0;
  ray.flags = 0;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcOccluded1(scene, &ctx, &ray);
  return ray.tfar < 0.0f;  // Embree sets tfar to -inf on a hit
}

namespace {
void embreeError(void*, RTCError code, const char* message) {
  logError(std::string("Embree error ") + std::to_string(int(code)) + ": " + (message ? message : ""));
}
}  // namespace

EmbreeSurfaces::EmbreeSurfaces(int threads) {
  const std::string config = "threads=" + std::to_string(threads) + ",set_affinity=0";
  device_ = rtcNewDevice(config.c_str());
  NIMBUS_CHECK_MSG(device_, "rtcNewDevice failed (error " << int(rtcGetDeviceError(nullptr)) << ")");
  rtcSetDeviceErrorFunction(device_, embreeError, nullptr);
}

EmbreeSurfaces::~EmbreeSurfaces() {
  if (top_) rtcReleaseScene(top_);
  if (shadowTop_) rtcReleaseScene(shadowTop_);
  cache_ = DerivedCache<const TriangleMesh*>{};  // the meshes' scenes, before their device
  rtcReleaseDevice(device_);
}

namespace {

// A mesh's BVH, built from copies of its vertices and triangles (Embree-owned
// buffers are padded as Embree needs; copying costs little).
RTCScene buildMeshScene(RTCDevice device, const TriangleMesh& mesh, bool dynamic) {
  RTCScene scene = rtcNewScene(device);
  // Robust (watertight) traversal: no rays slip between adjacent triangles.
  // It costs about 15 % of traversal time on the default scene.
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(scene, dynamic ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_HIGH);
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  // In a low-quality scene Embree builds each geometry at the geometry's own
  // quality (medium, a binned SAH build, unless set): low here is the
  // Morton build, about 3x faster on the terrain's tiles for about 10 %
  // slower rays (docs/benchmarks.md).
  if (dynamic) rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_LOW);
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                        3 * sizeof(float), mesh.positions.size()));
  std::memcpy(v, mesh.positions.data(), mesh.positions.size() * sizeof(vec3));
  auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                             3 * sizeof(uint32_t), mesh.triangleCount()));
  std::memcpy(idx, mesh.indices.data(), mesh.triangleCount() * 3 * sizeof(uint32_t));
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene);
  return scene;
}

}  // namespace

void EmbreeSurfaces::buildMissing(const FrameDescription& frame, Profiler& profiler) {
  struct Missing {
    std::shared_ptr<const MeshAsset> asset;
    const TriangleMesh* mesh;
    RTCScene scene = nullptr;
    double ms = 0.0;
  };
  std::vector<Missing> missing;
  for (const MeshDraw& draw : frame.meshes)
    for (const MeshInstance& inst : draw.asset->instances) {
      const TriangleMesh& mesh = draw.asset->meshes[inst.mesh];
      if (mesh.triangleCount() == 0 || cache_.find<MeshScene>(&mesh, draw.asset)) continue;
      if (std::any_of(missing.begin(), missing.end(), [&](const Missing& m) { return m.mesh == &mesh; })) continue;
      missing.push_back(Missing{draw.asset, &mesh});
    }
  // Each BVH on its own thread (the terrain's re-emitted tiles are many small
  // ones, which Embree would build one after the other); the cache and the
  // log are filled afterwards, in the frame's order.
  parallelFor(0, int(missing.size()), 1, [&](IndexRange r) {
    for (int i = r.begin(); i != r.end(); ++i) {
      Missing& m = missing[size_t(i)];
      const auto start = std::chrono::steady_clock::now();
      m.scene = buildMeshScene(device_, *m.mesh, m.asset->dynamic);
      m.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    }
  });
  size_t triangles = 0;
  for (const Missing& m : missing) triangles += m.mesh->triangleCount();
  profiler.counter("surfaces/bvhTrianglesBuilt", double(triangles));
  for (const Missing& m : missing) {
    if (!m.asset->dynamic)
      profiler.built("embree BVH for mesh '" + m.mesh->name + "' of " + m.asset->name + " (" +
                     std::to_string(m.mesh->triangleCount()) + " triangles, " + std::to_string(m.ms) +
                     " ms): first use");
    // About what Embree keeps: the vertex and index copies and a BVH node per triangle or so.
    const size_t bytes = m.mesh->positions.size() * sizeof(vec3) + m.mesh->triangleCount() * (3 * sizeof(uint32_t) + 64);
    cache_.store(m.mesh, std::make_shared<MeshScene>(m.scene), m.asset, bytes);
  }
}

void EmbreeSurfaces::commit(const FrameDescription& frame, Profiler& profiler) {
  cache_.beginFrame();  // BVHs of meshes the last frame did not draw go
  if (top_) rtcReleaseScene(top_);
  if (shadowTop_) rtcReleaseScene(shadowTop_);
  top_ = rtcNewScene(device_);
  shadowTop_ = nullptr;
  rtcSetSceneFlags(top_, RTC_SCENE_FLAG_ROBUST);
  instances_.clear();
  const auto buildStart = std::chrono::steady_clock::now();
  buildMissing(frame, profiler);
  profiler.record("render/surfaces/commitBvhs",
                  std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - buildStart).count());
  // A horizon counts only for the sun it was made for, and only when it is
  // the frame's one horizon: a second surface with its own (another
  // terrain) must shadow the first by rays, so then every draw traces them.
  const SunHorizon* only = nullptr;
  bool several = false;
  for (const MeshDraw& d : frame.meshes) {
    if (!frame.sun.present || !d.sunHorizon || d.sunHorizon->directionToSun() != frame.sun.directionToSun) continue;
    if (only && only != d.sunHorizon.get()) several = true;
    only = d.sunHorizon.get();
  }
  if (several) only = nullptr;
  auto horizonOf = [&](const MeshDraw& draw) -> const SunHorizon* {
    return only && draw.sunHorizon.get() == only ? only : nullptr;
  };
  const bool anyHorizon = only != nullptr;
  bool anyWithout = false;
  if (anyHorizon) {
    shadowTop_ = rtcNewScene(device_);
    rtcSetSceneFlags(shadowTop_, RTC_SCENE_FLAG_ROBUST);
  }
  auto attach = [&](RTCScene top, RTCScene child, const mat4& toWorld) {
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(g, child);
    rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, &toWorld[0][0]);
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(top, g);
    rtcReleaseGeometry(g);
    return id;
  };
  for (const MeshDraw& draw : frame.meshes) {
    const SunHorizon* horizon = horizonOf(draw);
    for (const MeshInstance& inst : draw.asset->instances) {
      const TriangleMesh& mesh = draw.asset->meshes[inst.mesh];
      if (mesh.triangleCount() == 0) continue;
      RTCScene child = cache_.find<MeshScene>(&mesh, draw.asset)->scene;
      const mat4 toWorld = draw.transform * inst.transform;
      const unsigned id = attach(top_, child, toWorld);
      NIMBUS_CHECK_EQ(id, unsigned(instances_.size()));
      if (anyHorizon && !horizon) {
        attach(shadowTop_, child, toWorld);
        anyWithout = true;
      }
      SurfaceInstance si;
      si.mesh = &mesh;
      si.material = mesh.material >= 0 && size_t(mesh.material) < draw.asset->materials.size()
                        ? &draw.asset->materials[size_t(mesh.material)]
                        : &defaultMaterial();
      si.toWorld = toWorld;
      si.normalToWorld = glm::transpose(glm::inverse(mat3(toWorld)));
      si.entity = draw.entity;
      si.sunHorizon = horizon;
      instances_.push_back(si);
    }
  }
  rtcCommitScene(top_);
  if (shadowTop_ && !anyWithout) {  // nothing but horizons: their points need no ray
    rtcReleaseScene(shadowTop_);
    shadowTop_ = nullptr;
  }
  if (shadowTop_) rtcCommitScene(shadowTop_);
}

}  // namespace nimbus
