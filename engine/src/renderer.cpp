#include "nimbus/engine/renderer.h"

#include <atomic>
#include <chrono>
#include <algorithm>
#include <cstring>
#include <map>

#include "embree_surfaces.h"
#include "frame_sun_visibility.h"
#include "nimbus/engine/compositor.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

constexpr int kBlock = 4;  // packet blocks are 4x4 pixels (16 lanes)

struct SurfaceSample {
  float t = kInfinity;  // distance along the ray; inf = sky
  unsigned instance = RTC_INVALID_GEOMETRY_ID;
  unsigned prim = 0;
  float u = 0.0f, v = 0.0f;
  vec3 geometricNormal{0.0f};  // world space, facing the viewer
  vec3 shadingNormal{0.0f};    // world space, on the geometric normal's side
};

// Scratch owned by one worker thread.
struct WorkerScratch {
  void resetCounters() {
    traceMs = shadeMs = compositeMs = mediaShadowMs = 0.0;
    mediaShadowRays = 0;
    mediumMs.clear();
    primaryRays = shadowRays = horizonTests = 0;
    overlapRays = 0;
  }
  RayBasis basis;
  double traceMs = 0.0;
  double shadeMs = 0.0;
  double compositeMs = 0.0;
  double mediaShadowMs = 0.0;
  uint64_t mediaShadowRays = 0;
  std::vector<double> mediumMs;  // per medium of the frame
  uint64_t primaryRays = 0;
  uint64_t shadowRays = 0;
  uint64_t horizonTests = 0;  // sun visibility answered by a SunHorizon
  std::vector<vec3> directions;
  std::vector<SurfaceSample> hits;
  std::vector<vec3> surface;  // shaded radiance per tile pixel
  std::vector<std::vector<MediumSegment>> segments;  // per medium
  std::vector<std::vector<uint32_t>> offsets;        // per medium, per pixel + 1
  std::vector<SegmentSpan> spans;
  std::vector<float> tSurface;      // per tile pixel: where the media end (surface or far plane)
  // Media asked again, unmerged, where their depth ranges overlap another's:
  // (pixel, medium) and the range of their segments in `unmerged`.
  struct Requery {
    uint32_t pixel, medium, begin, end;
  };
  std::vector<Requery> requeries;
  std::vector<MediumSegment> unmerged;
  std::vector<vec2> ranges;  // per medium of the pixel: [front, back] of its segments (empty: front > back)
  uint64_t overlapRays = 0;
  Compositor compositor;
};

struct TileRect {
  int x0, y0, x1, y1;
};

// Conservative test: can any ray of the tile pass through the box? Tests the
// box corners against the four side planes of the tile's frustum (through
// the camera and the tile's corner rays).
bool tileMaySee(const CameraView& cam, const TileRect& t, const Aabb& box) {
  if (box.empty()) return false;
  const vec3 d[4] = {cam.ray(float(t.x0), float(t.y0)).direction, cam.ray(float(t.x1), float(t.y0)).direction,
                     cam.ray(float(t.x1), float(t.y1)).direction, cam.ray(float(t.x0), float(t.y1)).direction};
  const vec3 centre = cam.ray(0.5f * float(t.x0 + t.x1), 0.5f * float(t.y0 + t.y1)).direction;
  for (int i = 0; i < 4; ++i) {
    vec3 n = glm::cross(d[i], d[(i + 1) % 4]);
    if (glm::dot(n, centre) < 0.0f) n = -n;
    bool allOutside = true;
    for (int c = 0; c < 8 && allOutside; ++c) {
      const vec3 corner((c & 1) ? box.max.x : box.min.x, (c & 2) ? box.max.y : box.min.y,
                        (c & 4) ? box.max.z : box.min.z);
      // A small slack keeps boxes that touch the plane.
      allOutside = glm::dot(n, corner - cam.position) < -1e-4f * glm::length(corner - cam.position);
    }
    if (allOutside) return false;
  }
  return true;
}

// One ray over [tNear, tFar] with no hit yet, for rtcIntersect1.
RTCRayHit rayHit(const vec3& origin, const vec3& dir, float tNear, float tFar) {
  RTCRayHit rh;
  rh.ray.org_x = origin.x;
  rh.ray.org_y = origin.y;
  rh.ray.org_z = origin.z;
  rh.ray.dir_x = dir.x;
  rh.ray.dir_y = dir.y;
  rh.ray.dir_z = dir.z;
  rh.ray.tnear = tNear;
  rh.ray.tfar = tFar;
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xffffffffu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

}  // namespace

struct Renderer::Impl {
  RenderSettings settings;
  int threads = 1;
  ThreadArena arena;
  EmbreeSurfaces surfaces;
  // Kept between frames so that tiles do not allocate in steady state.
  PerWorker<WorkerScratch> scratch;
  // This frame's media that cast sun shadows on surfaces, and their maps
  // (Coarse; built too when light shafts need them).
  std::vector<const Medium*> shadowMedia;
  std::vector<std::shared_ptr<const SunShadowMap>> shadowMaps;
  // Maps kept between frames for media whose shadows did not change.
  struct KeptMap {
    std::weak_ptr<const void> owner;
    uint64_t key = 0;
    vec3 towardsSun{0.0f};
    int resolution = 0, slices = 0;
    std::shared_ptr<const SunShadowMap> map;
  };
  std::vector<KeptMap> keptMaps;
  // The surfaces' sun-space depth map, kept while what it depends on stays:
  // the same surfaces (the same assets, alive, at the same transforms), sun,
  // region and resolution. It is then the map that building would give.
  struct KeptSurfaceMap {
    std::vector<std::weak_ptr<const MeshAsset>> assets;
    std::vector<mat4> transforms;
    vec3 towardsSun{0.0f};
    Aabb region;
    int resolution = 0;
    std::shared_ptr<const SurfaceShadowMap> map;
    bool matches(const FrameDescription& frame, const Aabb& r, int res) const {
      auto same = [](const auto& a, const auto& b) { return std::memcmp(&a, &b, sizeof a) == 0; };
      if (!map || assets.size() != frame.meshes.size() || !same(towardsSun, frame.sun.directionToSun) ||
          !same(region, r) || resolution != res)
        return false;
      for (size_t i = 0; i < assets.size(); ++i)
        if (assets[i].lock() != frame.meshes[i].asset || !same(transforms[i], frame.meshes[i].transform)) return false;
      return true;
    }
  };
  KeptSurfaceMap keptSurfaceMap;
  // Tiles done and to do in this render (progress(), read from other threads).
  std::atomic<int> tilesDone{0}, tilesTotal{0};
  std::atomic<bool> cancelled{false};  // cancel(): the remaining tiles are skipped

  explicit Impl(const RenderSettings& s)
      : settings(s),
        threads(s.threads > 0 ? s.threads : defaultConcurrency()),
        arena(threads),
        surfaces(threads) {}

  // Shading of one primary hit: Lambert with sun (shadowed) and sky ambient.
  vec3 shade(const FrameDescription& frame, const vec3& dir, const SurfaceSample& hit, bool sunVisible,
             float sunTransmittance = 1.0f) const;
  // exp(-optical depth) of the shadow-casting media from p towards the sun.
  float mediaTransmittance(const FrameDescription& frame, const vec3& p, WorkerScratch& w) const;
  // The same for the 16 lanes of a packet where `lanes` is set, from the
  // coarse maps (MediaShadows::Coarse).
  void mediaTransmittance16(const float* x, const float* y, const float* z, const bool* lanes, float* transmittance,
                            WorkerScratch& w) const;
  bool hitFacesSun(const FrameDescription& frame, const vec3& origin, const vec3& dir, const SurfaceSample& hit,
                   vec3& shadowOrigin) const;
  void surfaceTile(const FrameDescription& frame, const TileRect& tile, FrameImage& image, WorkerScratch& w) const;
  void mediaTile(const FrameDescription& frame, const TileRect& tile, FrameImage& image, WorkerScratch& w) const;
  void traceBlockPacket(const FrameDescription& frame, int bx, int by, const TileRect& tile, WorkerScratch& w) const;
  void tracePixelSingle(const FrameDescription& frame, int x, int y, const TileRect& tile, WorkerScratch& w) const;
};

namespace {

// World-space normals of a hit, both turned to face the viewer (two-sided shading).
void resolveNormals(const SurfaceInstance& inst, const vec3& dir, SurfaceSample& hit) {
  const TriangleMesh& m = *inst.mesh;
  const uint32_t i0 = m.indices[3 * hit.prim], i1 = m.indices[3 * hit.prim + 1], i2 = m.indices[3 * hit.prim + 2];
  vec3 geometric = inst.normalToWorld * glm::cross(m.positions[i1] - m.positions[i0], m.positions[i2] - m.positions[i0]);
  const float gl = glm::length(geometric);
  geometric = gl > 0.0f ? geometric / gl : -dir;
  vec3 shading = geometric;
  if (!m.normals.empty()) {
    const float w = 1.0f - hit.u - hit.v;
    const vec3 n = inst.normalToWorld * (w * m.normals[i0] + hit.u * m.normals[i1] + hit.v * m.normals[i2]);
    const float nl = glm::length(n);
    if (nl > 0.0f) shading = n / nl;
  }
  if (glm::dot(geometric, dir) > 0.0f) geometric = -geometric;
  if (glm::dot(shading, geometric) < 0.0f) shading = -shading;
  hit.geometricNormal = geometric;
  hit.shadingNormal = shading;
}

}  // namespace

bool Renderer::Impl::hitFacesSun(const FrameDescription& frame, const vec3& origin, const vec3& dir,
                                 const SurfaceSample& hit, vec3& shadowOrigin) const {
  if (!frame.sun.present || hit.instance == RTC_INVALID_GEOMETRY_ID) return false;
  const vec3& ng = hit.geometricNormal;
  if (glm::dot(ng, frame.sun.directionToSun) <= 0.0f) return false;
  const vec3 p = origin + hit.t * dir;
  // The offset covers the hit's rounding error, which grows with the ray's
  // length (hit.t) and, far less, with the coordinates' magnitude (float
  // ulps): scaling it with |p| alone would lift shadow rays by metres far
  // from the world origin.
  const float scale = 1.0f + hit.t + 0.01f * std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)});
  shadowOrigin = p + ng * (2.0e-4f * scale);
  return true;
}

float Renderer::Impl::mediaTransmittance(const FrameDescription& frame, const vec3& p, WorkerScratch& w) const {
  if (shadowMedia.empty()) return 1.0f;
  ++w.mediaShadowRays;
  double tau = 0.0;
  const Ray toSun{p, frame.sun.directionToSun};
  for (size_t m = 0; m < shadowMedia.size(); ++m) {
    if (settings.mediaShadows == MediaShadows::Coarse) {
      tau += shadowMaps[m]->opticalDepth(p);
    } else {
      float a, b;
      if (intersectAabb(toSun, shadowMedia[m]->bounds(), 0.0f, kInfinity, a, b))
        tau += shadowMedia[m]->opticalDepth(toSun, a, b);
    }
  }
  return tau == 0.0 ? 1.0f : float(std::exp(-tau));  // exp(-0) is 1: no call for a point no medium shadows
}

void Renderer::Impl::mediaTransmittance16(const float* x, const float* y, const float* z, const bool* lanes,
                                          float* transmittance, WorkerScratch& w) const {
  // mediaTransmittance with the coarse maps, 8 points a map at a time
  // (SunShadowMap::opticalDepth8): each lane's optical depths summed in
  // double in the media's order, then its exp, so every lane keeps the bits
  // of mediaTransmittance at its point (the single-ray path).
  double tau[16] = {};
  for (int half = 0; half < 16; half += 8) {
    bool any = false;
    for (int l = half; l < half + 8; ++l) any = any || lanes[l];
    if (!any) continue;
    for (size_t m = 0; m < shadowMedia.size(); ++m) {
      alignas(32) float depth[8];
      shadowMaps[m]->opticalDepth8(x + half, y + half, z + half, depth);
      for (int l = 0; l < 8; ++l) tau[half + l] += double(depth[l]);
    }
  }
  for (int l = 0; l < 16; ++l) {
    if (!lanes[l]) continue;
    ++w.mediaShadowRays;
    transmittance[l] = tau[l] == 0.0 ? 1.0f : float(std::exp(-tau[l]));
  }
}

vec3 Renderer::Impl::shade(const FrameDescription& frame, const vec3& dir, const SurfaceSample& hit,
                           bool sunVisible, float sunTransmittance) const {
  const SurfaceInstance& inst = surfaces.instance(hit.instance);
  const TriangleMesh& m = *inst.mesh;
  const vec3& n = hit.shadingNormal;
  (void)dir;

  const uint32_t i0 = m.indices[3 * hit.prim], i1 = m.indices[3 * hit.prim + 1], i2 = m.indices[3 * hit.prim + 2];
  const float w = 1.0f - hit.u - hit.v;
  const Material& material = *inst.material;
  vec4 base = material.baseColorFactor;
  const vec2 uv = m.uvs.empty() ? vec2(0.0f) : w * m.uvs[i0] + hit.u * m.uvs[i1] + hit.v * m.uvs[i2];
  if (material.baseColorTexture && !m.uvs.empty())
    base *= material.baseColorTexture->sample(vec2(material.baseColorUvTransform * vec3(uv, 1.0f)));
  if (!m.colors.empty()) base *= w * m.colors[i0] + hit.u * m.colors[i1] + hit.v * m.colors[i2];
  const vec3 albedo = glm::clamp(vec3(base), vec3(0.0f), vec3(1.0f));

  vec3 irradiance = frame.sky.irradiance(n);
  if (frame.sun.present && sunVisible)
    irradiance += frame.sun.irradiance * (sunTransmittance * std::max(0.0f, glm::dot(n, frame.sun.directionToSun)));
  vec3 radiance = albedo * irradiance * (1.0f / kPi);
  if (material.emissive != vec3(0.0f)) {
    vec3 e = material.emissive;
    if (material.emissiveTexture && !m.uvs.empty())
      e *= vec3(material.emissiveTexture->sample(vec2(material.emissiveUvTransform * vec3(uv, 1.0f))));
    radiance += e;
  }
  return radiance;
}

void Renderer::Impl::traceBlockPacket(const FrameDescription& frame, int bx, int by, const TileRect& tile,
                                      WorkerScratch& w) const {
  const CameraView& cam = frame.camera;
  const RayBasis& basis = w.basis;
  const int tileW = tile.x1 - tile.x0;
  alignas(64) int valid[16];
  alignas(64) RTCRayHit16 rh;
  int index[16];
  const vec3 forward = cam.forward();
  for (int lane = 0; lane < 16; ++lane) {
    const int x = bx + lane % kBlock, y = by + lane / kBlock;
    const bool inside = x < tile.x1 && y < tile.y1;
    valid[lane] = inside ? -1 : 0;
    index[lane] = inside ? (y - tile.y0) * tileW + (x - tile.x0) : -1;
    const vec3 dir = inside ? basis.direction(float(x) + cam.subpixel.x, float(y) + cam.subpixel.y) : forward;
    if (inside) w.directions[size_t(index[lane])] = dir;
    rh.ray.org_x[lane] = cam.position.x;
    rh.ray.org_y[lane] = cam.position.y;
    rh.ray.org_z[lane] = cam.position.z;
    rh.ray.dir_x[lane] = dir.x;
    rh.ray.dir_y[lane] = dir.y;
    rh.ray.dir_z[lane] = dir.z;
    rh.ray.tnear[lane] = cam.nearT(dir, forward);
    rh.ray.tfar[lane] = cam.farT(dir, forward);
    rh.ray.time[lane] = 0.0f;
    rh.ray.mask[lane] = 0xffffffffu;
    rh.ray.id[lane] = unsigned(lane);
    rh.ray.flags[lane] = 0;
    rh.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
  }
  const auto t0 = Clock::now();
  if (!surfaces.empty()) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcIntersect16(valid, surfaces.scene(), &ctx, &rh);
  }
  for (int lane = 0; lane < 16; ++lane) {
    if (!valid[lane]) continue;
    ++w.primaryRays;
    SurfaceSample& s = w.hits[size_t(index[lane])];
    s = SurfaceSample{};
    if (rh.hit.geomID[lane] != RTC_INVALID_GEOMETRY_ID) {
      s.t = rh.ray.tfar[lane];
      s.instance = rh.hit.instID[0][lane];
      s.prim = rh.hit.primID[lane];
      s.u = rh.hit.u[lane];
      s.v = rh.hit.v[lane];
      resolveNormals(surfaces.instance(s.instance), w.directions[size_t(index[lane])], s);
    }
  }
  // Shadow rays for the same 16 lanes, each against its shadow scene: a
  // point on a surface with a sun horizon asks it first, then traces against
  // the other surfaces only (sun_horizon.h); lanes go in at most two calls.
  alignas(64) int shadowValid[16];
  alignas(64) RTCRay16 shadow;
  RTCScene laneScene[16];
  bool facesSun[16];
  for (int lane = 0; lane < 16; ++lane) {
    shadowValid[lane] = 0;
    laneScene[lane] = nullptr;
    vec3 so(0.0f);
    facesSun[lane] = valid[lane] && hitFacesSun(frame, cam.position, w.directions[size_t(index[lane])],
                                                w.hits[size_t(index[lane])], so);
    if (facesSun[lane] && settings.shadows) {
      const SurfaceInstance& inst = surfaces.instance(w.hits[size_t(index[lane])].instance);
      if (inst.sunHorizon) {
        ++w.horizonTests;
        if (!inst.sunHorizon->sunVisible(so)) facesSun[lane] = false;
      }
      if (facesSun[lane]) laneScene[lane] = surfaces.shadowScene(inst);
    }
    shadow.org_x[lane] = so.x;
    shadow.org_y[lane] = so.y;
    shadow.org_z[lane] = so.z;
    shadow.dir_x[lane] = frame.sun.directionToSun.x;
    shadow.dir_y[lane] = frame.sun.directionToSun.y;
    shadow.dir_z[lane] = frame.sun.directionToSun.z;
    shadow.tnear[lane] = 0.0f;
    shadow.tfar[lane] = kInfinity;
    shadow.time[lane] = 0.0f;
    shadow.mask[lane] = 0xffffffffu;
    shadow.id[lane] = unsigned(lane);
    shadow.flags[lane] = 0;
  }
  for (int first = 0; first < 16; ++first) {
    RTCScene scene = laneScene[first];
    if (!scene || shadowValid[first]) continue;
    alignas(64) int callValid[16];
    int lanes = 0;
    for (int lane = 0; lane < 16; ++lane) {
      callValid[lane] = laneScene[lane] == scene && !shadowValid[lane] ? -1 : 0;
      if (callValid[lane]) {
        shadowValid[lane] = -1;
        ++lanes;
      }
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcOccluded16(callValid, scene, &ctx, &shadow);
    w.shadowRays += uint64_t(lanes);
  }
  const auto t1 = Clock::now();
  w.traceMs += std::chrono::duration<double, std::milli>(t1 - t0).count();
  // Occluded rays get tfar = -inf from Embree.
  bool sunVisible[16];
  float sunT[16];
  for (int lane = 0; lane < 16; ++lane) {
    sunVisible[lane] = valid[lane] && facesSun[lane] && (!shadowValid[lane] || shadow.tfar[lane] >= 0.0f);
    sunT[lane] = 1.0f;
  }
  auto t2 = t1;
  if (!shadowMedia.empty()) {
    if (settings.mediaShadows == MediaShadows::Coarse) {
      mediaTransmittance16(shadow.org_x, shadow.org_y, shadow.org_z, sunVisible, sunT, w);
    } else {
      for (int lane = 0; lane < 16; ++lane)
        if (sunVisible[lane])
          sunT[lane] = mediaTransmittance(frame, vec3(shadow.org_x[lane], shadow.org_y[lane], shadow.org_z[lane]), w);
    }
    t2 = Clock::now();
    w.mediaShadowMs += std::chrono::duration<double, std::milli>(t2 - t1).count();
  }
  for (int lane = 0; lane < 16; ++lane) {
    if (!valid[lane]) continue;
    const size_t i = size_t(index[lane]);
    const SurfaceSample& s = w.hits[i];
    if (s.instance == RTC_INVALID_GEOMETRY_ID)
      w.surface[i] = frame.sky.radiance(w.directions[i]);
    else
      w.surface[i] = shade(frame, w.directions[i], s, sunVisible[lane], sunT[lane]);
  }
  w.shadeMs += msSince(t2);
}

void Renderer::Impl::tracePixelSingle(const FrameDescription& frame, int x, int y, const TileRect& tile,
                                      WorkerScratch& w) const {
  const CameraView& cam = frame.camera;
  const size_t i = size_t((y - tile.y0) * (tile.x1 - tile.x0) + (x - tile.x0));
  const vec3 dir = w.basis.direction(float(x) + cam.subpixel.x, float(y) + cam.subpixel.y);
  w.directions[i] = dir;
  const auto t0 = Clock::now();
  SurfaceSample s;
  if (!surfaces.empty()) {
    RTCRayHit rh = rayHit(cam.position, dir, cam.nearT(dir), cam.farT(dir));
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcIntersect1(surfaces.scene(), &ctx, &rh);
    if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
      s.t = rh.ray.tfar;
      s.instance = rh.hit.instID[0];
      s.prim = rh.hit.primID;
      s.u = rh.hit.u;
      s.v = rh.hit.v;
      resolveNormals(surfaces.instance(s.instance), dir, s);
    }
  }
  ++w.primaryRays;
  vec3 so;
  bool sunVisible = hitFacesSun(frame, cam.position, dir, s, so);
  if (sunVisible && settings.shadows) {
    const SurfaceInstance& inst = surfaces.instance(s.instance);
    if (inst.sunHorizon) {
      ++w.horizonTests;
      sunVisible = inst.sunHorizon->sunVisible(so);
    }
    if (RTCScene scene = surfaces.shadowScene(inst); sunVisible && scene) {
      sunVisible = !occluded(scene, so, frame.sun.directionToSun, 0.0f);
      ++w.shadowRays;
    }
  }
  const auto t1 = Clock::now();
  w.traceMs += std::chrono::duration<double, std::milli>(t1 - t0).count();
  w.hits[i] = s;
  if (s.instance == RTC_INVALID_GEOMETRY_ID) {
    w.surface[i] = frame.sky.radiance(dir);
  } else {
    float sunT = 1.0f;
    if (sunVisible && !shadowMedia.empty()) {
      const auto t2 = Clock::now();
      sunT = mediaTransmittance(frame, so, w);
      w.mediaShadowMs += msSince(t2);
    }
    w.surface[i] = shade(frame, dir, s, sunVisible, sunT);
  }
  w.shadeMs += msSince(t1);
}

void Renderer::Impl::surfaceTile(const FrameDescription& frame, const TileRect& tile, FrameImage& image,
                                 WorkerScratch& w) const {
  const int tileW = tile.x1 - tile.x0, tileH = tile.y1 - tile.y0;
  const size_t n = size_t(tileW) * size_t(tileH);
  w.directions.resize(n);
  w.hits.resize(n);
  w.surface.resize(n);
  if (surfaces.empty()) {
    // Nothing to hit: every pixel sees the sky (the traced paths' answer
    // for a ray that hits nothing, without their rays and shadow setup).
    // Timed as the traced paths time it: the sky's lookups are shading.
    const CameraView& cam = frame.camera;
    for (int y = tile.y0; y < tile.y1; ++y)
      for (int x = tile.x0; x < tile.x1; ++x) {
        const size_t i = size_t((y - tile.y0) * tileW + (x - tile.x0));
        w.directions[i] = w.basis.direction(float(x) + cam.subpixel.x, float(y) + cam.subpixel.y);
        w.hits[i] = SurfaceSample{};
      }
    const auto start = Clock::now();
    for (size_t i = 0; i < n; ++i) w.surface[i] = frame.sky.radiance(w.directions[i]);
    w.primaryRays += n;
    w.shadeMs += msSince(start);
  } else if (settings.rayMode == RayMode::Packet) {
    for (int by = tile.y0; by < tile.y1; by += kBlock)
      for (int bx = tile.x0; bx < tile.x1; bx += kBlock) traceBlockPacket(frame, bx, by, tile, w);
  } else {
    for (int y = tile.y0; y < tile.y1; ++y)
      for (int x = tile.x0; x < tile.x1; ++x) tracePixelSingle(frame, x, y, tile, w);
  }
  for (int y = tile.y0; y < tile.y1; ++y) {
    for (int x = tile.x0; x < tile.x1; ++x) {
      const size_t i = size_t((y - tile.y0) * tileW + (x - tile.x0));
      image.at(x, y) = w.surface[i];
      image.depth[size_t(y) * size_t(image.width) + size_t(x)] = w.hits[i].t;
    }
  }
}

void Renderer::Impl::mediaTile(const FrameDescription& frame, const TileRect& tile, FrameImage& image,
                               WorkerScratch& w) const {
  // The surfaces of this tile are in the image (radiance and depth); the
  // media composite over them.
  const int tileW = tile.x1 - tile.x0, tileH = tile.y1 - tile.y0;
  const size_t n = size_t(tileW) * size_t(tileH);
  const CameraView& cam = frame.camera;
  const size_t mediaCount = frame.media.size();
  w.directions.resize(n);
  w.tSurface.resize(n);
  const vec3 forward = cam.forward();
  for (int y = tile.y0; y < tile.y1; ++y)
    for (int x = tile.x0; x < tile.x1; ++x) {
      const size_t i = size_t((y - tile.y0) * tileW + (x - tile.x0));
      w.directions[i] = w.basis.direction(float(x) + cam.subpixel.x, float(y) + cam.subpixel.y);
      w.tSurface[i] =
          std::min(image.depth[size_t(y) * size_t(image.width) + size_t(x)], cam.farT(w.directions[i], forward));
    }

  // Each medium's segments for every pixel of the tile, merged where the
  // medium can (PixelRay::alone), then composite.
  w.segments.resize(mediaCount);
  w.offsets.resize(mediaCount);
  w.mediumMs.resize(mediaCount, 0.0);
  for (size_t m = 0; m < mediaCount; ++m) {
    const auto start = Clock::now();
    std::vector<MediumSegment>& segs = w.segments[m];
    std::vector<uint32_t>& off = w.offsets[m];
    segs.clear();
    off.assign(n + 1, 0);
    if (!tileMaySee(cam, tile, frame.media[m]->bounds())) {
      w.mediumMs[m] += msSince(start);
      continue;  // no ray of this tile reaches the medium
    }
    for (int y = tile.y0; y < tile.y1; ++y) {
      for (int x = tile.x0; x < tile.x1; ++x) {
        const size_t i = size_t((y - tile.y0) * tileW + (x - tile.x0));
        const vec3& dir = w.directions[i];
        frame.media[m]->segments(PixelRay{Ray{cam.position, dir}, x, y, true}, cam.nearT(dir, forward), w.tSurface[i],
                                 segs);
        off[i + 1] = uint32_t(segs.size());
      }
    }
    w.mediumMs[m] += msSince(start);
  }
  // Where two media's depth ranges along the ray overlap, a merged segment
  // would put all of one medium in front of or behind the other: ask each
  // overlapping medium again, unmerged, so that the compositor interleaves
  // them. Only those pixels pay for it.
  w.requeries.clear();
  w.unmerged.clear();
  if (mediaCount > 1) {
    w.ranges.resize(mediaCount);
    for (int y = tile.y0; y < tile.y1; ++y) {
      for (int x = tile.x0; x < tile.x1; ++x) {
        const size_t i = size_t((y - tile.y0) * tileW + (x - tile.x0));
        int present = 0;
        for (size_t m = 0; m < mediaCount; ++m) {
          const uint32_t a = w.offsets[m][i], b = w.offsets[m][i + 1];
          w.ranges[m] = a < b ? vec2(w.segments[m][a].tNear, w.segments[m][b - 1].tFar) : vec2(1.0f, 0.0f);
          present += a < b ? 1 : 0;
        }
        if (present < 2) continue;
        for (size_t m = 0; m < mediaCount; ++m) {
          const vec2 r = w.ranges[m];
          if (r.x > r.y) continue;
          bool overlaps = false;
          for (size_t k = 0; k < mediaCount && !overlaps; ++k) {
            const vec2 o = w.ranges[k];
            overlaps = k != m && o.x <= o.y && o.x < r.y && r.x < o.y;
          }
          if (!overlaps) continue;
          const auto start = Clock::now();
          const vec3& dir = w.directions[i];
          const uint32_t begin = uint32_t(w.unmerged.size());
          frame.media[m]->segments(PixelRay{Ray{cam.position, dir}, x, y, false}, cam.nearT(dir, forward), w.tSurface[i],
                                   w.unmerged);
          w.requeries.push_back({uint32_t(i), uint32_t(m), begin, uint32_t(w.unmerged.size())});
          ++w.overlapRays;
          w.mediumMs[m] += msSince(start);
        }
      }
    }
  }
  const auto start = Clock::now();
  w.spans.resize(mediaCount);
  size_t requery = 0;  // the re-queries are in pixel order
  for (int y = tile.y0; y < tile.y1; ++y) {
    for (int x = tile.x0; x < tile.x1; ++x) {
      const size_t i = size_t((y - tile.y0) * tileW + (x - tile.x0));
      for (size_t m = 0; m < mediaCount; ++m)
        w.spans[m] = SegmentSpan(w.segments[m].data() + w.offsets[m][i], w.offsets[m][i + 1] - w.offsets[m][i]);
      for (; requery < w.requeries.size() && w.requeries[requery].pixel == i; ++requery) {
        const WorkerScratch::Requery& q = w.requeries[requery];
        w.spans[q.medium] = SegmentSpan(w.unmerged.data() + q.begin, q.end - q.begin);
      }
      const CompositeResult r = w.compositor.composite(w.spans, w.tSurface[i], image.at(x, y));
      image.at(x, y) = r.radiance;
    }
  }
  w.compositeMs += msSince(start);
}

Renderer::Renderer(const RenderSettings& settings) : impl_(std::make_unique<Impl>(settings)) {}
Renderer::~Renderer() = default;

const RenderSettings& Renderer::settings() const { return impl_->settings; }
int Renderer::threadCount() const { return impl_->threads; }

float Renderer::progress() const {
  const int total = impl_->tilesTotal.load(std::memory_order_relaxed);
  return total > 0 ? std::min(1.0f, float(impl_->tilesDone.load(std::memory_order_relaxed)) / float(total)) : 0.0f;
}

PickHit Renderer::pick(const FrameDescription& frame, float x, float y) const {
  PickHit best;
  if (!frame.hasCamera) return best;
  const CameraView& cam = frame.camera;
  const vec3 dir = cam.basis().direction(x, y);
  const float tNear = cam.nearT(dir);
  float tFar = cam.farT(dir);
  if (!impl_->surfaces.empty()) {
    RTCRayHit rh = rayHit(cam.position, dir, tNear, tFar);
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcIntersect1(impl_->surfaces.scene(), &ctx, &rh);
    if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
      best = PickHit{true, false, impl_->surfaces.instance(rh.hit.instID[0]).entity, rh.ray.tfar};
      tFar = rh.ray.tfar;
    }
  }
  // Media by their bounds: the nearest entry in front of the surface. Media
  // around the camera (their bounds hold it) are picked only when the ray
  // meets nothing else, so that a fog layer one stands in does not hide
  // everything in it.
  float entered = INFINITY;
  PickHit around;
  for (const auto& m : frame.media) {
    if (m->entity() == Medium::kNoEntity) continue;
    float t0, t1;
    if (!intersectAabb(Ray{cam.position, dir}, m->bounds(), tNear, tFar, t0, t1)) continue;
    if (t0 <= tNear) {
      if (!around.hit) around = PickHit{true, true, m->entity(), t0};
    } else if (t0 < entered) {
      entered = t0;
      best = PickHit{true, true, m->entity(), t0};
    }
  }
  if (!best.hit) best = around;
  return best;
}

vec2 subpixelSample(int k, int n) {
  if (n <= 1) return vec2(0.5f);
  const int side = int(std::lround(std::sqrt(double(n))));
  if (side * side == n) return vec2((float(k % side) + 0.5f) / float(side), (float(k / side) + 0.5f) / float(side));
  // Roberts' R2 sequence: well spread for any count.
  const double a1 = 0.7548776662466927, a2 = 0.5698402909980532;
  const double x = 0.5 + a1 * double(k), y = 0.5 + a2 * double(k);
  return vec2(float(x - std::floor(x)), float(y - std::floor(y)));
}

Status Renderer::render(FrameDescription& frame, FrameImage& image, Profiler& profiler) {
  if (!frame.hasCamera) return Error("", "", "the scene has no camera (an entity with camera and transform)");
  const CameraView& cam = frame.camera;
  if (cam.width <= 0 || cam.height <= 0) return Error("", "", "image size must be positive");
  // Rays must be finite (Embree asserts otherwise): a camera path or a
  // transform gone wrong stops here with a message.
  const glm::vec4 q(cam.rotation.x, cam.rotation.y, cam.rotation.z, cam.rotation.w);
  if (glm::any(glm::isnan(cam.position)) || glm::any(glm::greaterThan(glm::abs(cam.position), vec3(kMaxCoordinate))) ||
      glm::any(glm::isnan(q)) || glm::any(glm::isinf(q)) || !(cam.verticalFovRadians > 0.0f && cam.verticalFovRadians < kPi))
    return Error("", "", "the camera is not finite or lies beyond 1e9 m (position " + std::to_string(cam.position.x) + ", " +
                             std::to_string(cam.position.y) + ", " + std::to_string(cam.position.z) + ")");
  const auto renderStart = Clock::now();
  image.resize(cam.width, cam.height);
  profiler.counter("camera/insideSolid", frame.insideSolid.present ? 1.0 : 0.0);
  if (frame.insideSolid.present) {
    // Every ray starts inside the solid: nothing else can be seen.
    const vec3 up(0.0f, 1.0f, 0.0f);
    vec3 irradiance = frame.sky.irradiance(up);
    if (frame.sun.present) irradiance += frame.sun.irradiance * std::max(0.0f, frame.sun.directionToSun.y);
    const vec3 radiance = glm::clamp(frame.insideSolid.albedo, vec3(0.0f), vec3(1.0f)) * irradiance * (1.0f / kPi);
    std::fill(image.color.begin(), image.color.end(), radiance);
    std::fill(image.depth.begin(), image.depth.end(), cam.nearPlane);
    profiler.record("render", msSince(renderStart));
    return Ok{};
  }

  {
    Profiler::Scope scope(profiler, "render/surfaces/commit");
    impl_->arena.execute([&] { impl_->surfaces.commit(frame, profiler); });
  }
  const bool packet = impl_->settings.rayMode == RayMode::Packet;
  int tile = std::max(1, impl_->settings.tileSize);
  if (packet) tile = (tile + kBlock - 1) / kBlock * kBlock;
  const int tilesX = (cam.width + tile - 1) / tile, tilesY = (cam.height + tile - 1) / tile;

  impl_->tilesDone.store(0, std::memory_order_relaxed);
  impl_->tilesTotal.store(tilesX * tilesY * (frame.media.empty() ? 1 : 2) * std::max(1, impl_->settings.samplesPerPixel),
                          std::memory_order_relaxed);
  PerWorker<WorkerScratch>& scratch = impl_->scratch;
  scratch.forEach([](WorkerScratch& w) { w.resetCounters(); });
  const RayBasis basis = cam.basis();
  auto forTiles = [&](auto&& fn) {
    impl_->arena.execute([&] {
      parallelFor(
          0, tilesX * tilesY, 1,
          [&](IndexRange r) {
            WorkerScratch& w = scratch.local();
            w.basis = basis;
            for (int t = r.begin(); t != r.end(); ++t) {
              if (impl_->cancelled.load(std::memory_order_relaxed)) return;
              const int tx = t % tilesX, ty = t / tilesX;
              const TileRect rect{tx * tile, ty * tile, std::min(cam.width, (tx + 1) * tile),
                                  std::min(cam.height, (ty + 1) * tile)};
              fn(rect, w);
              impl_->tilesDone.fetch_add(1, std::memory_order_relaxed);
            }
          },
          Partition::Simple);
    });
  };
  // Who shadows the sun for whom: media on surfaces (media shadows), and
  // surfaces and other media on lit media (light shafts).
  const RenderSettings& settings = impl_->settings;
  impl_->shadowMedia.clear();
  impl_->shadowMaps.clear();
  std::vector<Medium*> litMedia;
  std::vector<const Medium*> casters;
  if (frame.sun.present) {
    for (const auto& m : frame.media) {
      if (m->castsShadows()) casters.push_back(m.get());
      if (settings.lightShafts != LightShafts::Off && m->receivesSunLight()) litMedia.push_back(m.get());
    }
  }
  // Light shafts: a lit medium with a surface or another medium that may shadow it.
  bool castersForLit = false;
  for (const Medium* l : litMedia)
    for (const Medium* c : casters) castersForLit = castersForLit || c != l;
  const bool sunLightNeeded = !litMedia.empty() && (!impl_->surfaces.empty() || castersForLit);
  const bool surfaceShadows = settings.mediaShadows != MediaShadows::Off && frame.sun.present && !impl_->surfaces.empty();
  if (surfaceShadows || castersForLit) impl_->shadowMedia = casters;
  const bool mapsNeeded = (surfaceShadows && settings.mediaShadows == MediaShadows::Coarse) ||
                          (castersForLit && (settings.lightShafts == LightShafts::Coarse ||
                                             settings.lightShafts == LightShafts::Fine));
  if (mapsNeeded && !impl_->shadowMedia.empty()) {
    Profiler::Scope scope(profiler, "render/media/shadowMaps");
    const int res = impl_->settings.shadowMapResolution, slices = impl_->settings.shadowMapSlices;
    const vec3 sun = frame.sun.directionToSun;
    size_t bytes = 0, built = 0, kept = 0;
    std::vector<Impl::KeptMap> keep;
    impl_->arena.execute([&] {
      for (const Medium* m : impl_->shadowMedia) {
        const ShadowIdentity id = m->shadowIdentity();
        std::shared_ptr<const SunShadowMap> map;
        if (id.key != 0)
          for (const Impl::KeptMap& k : impl_->keptMaps)
            if (k.key == id.key && k.owner.lock() == id.owner && k.towardsSun == sun && k.resolution == res &&
                k.slices == slices)
              map = k.map;
        if (map) {
          ++kept;
        } else {
          map = std::make_shared<const SunShadowMap>(SunShadowMap::build(*m, sun, res, slices));
          ++built;
        }
        if (id.key != 0) keep.push_back(Impl::KeptMap{id.owner, id.key, sun, res, slices, map});
        impl_->shadowMaps.push_back(map);
        bytes += map->bytes();
      }
    });
    impl_->keptMaps = std::move(keep);  // maps of media gone or changed are dropped
    profiler.counter("shadows/mapBytes", double(bytes));
    profiler.counter("shadows/mapsBuilt", double(built));
    profiler.counter("shadows/mapsKept", double(kept));
  }
  // The sun inside lit media: the surfaces' sun-space depth map over them
  // (coarse and fine) and the casters.
  std::shared_ptr<const SunVisibility> sunLight;
  if (sunLightNeeded) {
    Profiler::Scope scope(profiler, "render/media/sunLight");
    std::shared_ptr<const SurfaceShadowMap> surfaceMap;
    if (settings.lightShafts != LightShafts::Exact && !impl_->surfaces.empty()) {
      Aabb region;
      for (const Medium* m : litMedia) region.extend(m->bounds());
      Impl::KeptSurfaceMap& kept = impl_->keptSurfaceMap;
      const bool keep = kept.matches(frame, region, settings.lightShaftMapResolution);
      if (keep) {
        surfaceMap = kept.map;
      } else {
        impl_->arena.execute([&] {
          surfaceMap = std::make_shared<const SurfaceShadowMap>(SurfaceShadowMap::build(
              impl_->surfaces, frame.sun.directionToSun, region, settings.lightShaftMapResolution));
        });
        kept.towardsSun = frame.sun.directionToSun;
        kept.region = region;
        kept.resolution = settings.lightShaftMapResolution;
        kept.map = surfaceMap;
        kept.assets.clear();  // the vectors keep their storage from frame to frame
        kept.transforms.clear();
        for (const MeshDraw& d : frame.meshes) {
          kept.assets.push_back(d.asset);
          kept.transforms.push_back(d.transform);
        }
      }
      profiler.counter("shadows/surfaceMapBytes", double(surfaceMap->bytes()));
      profiler.counter("shadows/surfaceMapKept", keep ? 1.0 : 0.0);
    }
    std::vector<ShadowCaster> shadowCasters;
    for (size_t i = 0; i < impl_->shadowMedia.size(); ++i)
      shadowCasters.push_back(ShadowCaster{impl_->shadowMedia[i], i < impl_->shadowMaps.size() ? impl_->shadowMaps[i] : nullptr});
    sunLight = std::make_shared<const FrameSunVisibility>(frame.sun.directionToSun, settings.lightShafts,
                                                      impl_->surfaces.empty() ? nullptr : impl_->surfaces.scene(),
                                                      std::move(surfaceMap), std::move(shadowCasters));
  }
  if (!surfaceShadows) {
    impl_->shadowMedia.clear();  // the surfaces' shading asks no medium
    impl_->shadowMaps.clear();
  }
  // One sample: the surfaces, the media's preparation, the media over the
  // surfaces, each pixel's ray through x + subpixel.
  auto renderSample = [&](FrameImage& target) {
    // Phase 1: the opaque surfaces of the whole frame (radiance and depth).
    forTiles([&](const TileRect& rect, WorkerScratch& w) { impl_->surfaceTile(frame, rect, target, w); });
    // Phase 2: media that need the whole view and the depth (rasterising ones).
    if (!frame.media.empty()) {
      Profiler::Scope scope(profiler, "render/media/prepare");
      static const std::shared_ptr<const SunVisibility> none;
      impl_->arena.execute([&] {
        for (auto& m : frame.media) {
          const bool lit = sunLight && std::find(litMedia.begin(), litMedia.end(), m.get()) != litMedia.end();
          m->prepare(cam, target.depth.data(), lit ? sunLight : none);
        }
      });
    }
    // Phase 3: each pixel's media over its surface.
    if (!frame.media.empty())
      forTiles([&](const TileRect& rect, WorkerScratch& w) { impl_->mediaTile(frame, rect, target, w); });
    for (const auto& m : frame.media) m->report(profiler);  // after the work the counters count
  };
  const int spp = std::max(1, settings.samplesPerPixel);
  if (spp == 1) {
    frame.camera.subpixel = vec2(0.5f);
    renderSample(image);
  } else {
    // Anti-aliasing: the mean of spp samples at fixed offsets, summed in
    // sample order (bit-identical on any thread count); depth is the
    // nearest any sample saw.
    FrameImage sample;
    sample.resize(cam.width, cam.height);
    std::fill(image.color.begin(), image.color.end(), vec3(0.0f));
    std::fill(image.depth.begin(), image.depth.end(), kInfinity);
    for (int k = 0; k < spp; ++k) {
      frame.camera.subpixel = subpixelSample(k, spp);
      renderSample(sample);
      for (size_t i = 0; i < image.color.size(); ++i) {
        image.color[i] += sample.color[i];
        image.depth[i] = std::min(image.depth[i], sample.depth[i]);
      }
    }
    const float inv = 1.0f / float(spp);
    for (vec3& c : image.color) c *= inv;
    frame.camera.subpixel = vec2(0.5f);
    profiler.counter("render/samplesPerPixel", double(spp));
  }

  double trace = 0, shade = 0, composite = 0;
  uint64_t primary = 0, shadow = 0, horizon = 0, overlap = 0, mediaShadowRays = 0;
  double mediaShadowMs = 0.0;
  std::vector<double> medium(frame.media.size(), 0.0);
  scratch.forEach([&](const WorkerScratch& w) {
    trace += w.traceMs;
    shade += w.shadeMs;
    composite += w.compositeMs;
    primary += w.primaryRays;
    shadow += w.shadowRays;
    horizon += w.horizonTests;
    overlap += w.overlapRays;
    mediaShadowRays += w.mediaShadowRays;
    mediaShadowMs += w.mediaShadowMs;
    for (size_t m = 0; m < w.mediumMs.size(); ++m) medium[m] += w.mediumMs[m];
  });
  if (impl_->surfaces.empty())
    profiler.recordNotRun("render/surfaces/trace");  // every pixel saw the sky untraced (surfaceTile)
  else
    profiler.record("render/surfaces/trace", trace, true);
  profiler.record("render/surfaces/shade", shade, true);
  // One entry per kind of medium (all homogeneous boxes together, say).
  std::map<std::string, double> byKind;
  std::vector<std::string> kindOrder;
  for (size_t m = 0; m < frame.media.size(); ++m) {
    const std::string kind(frame.media[m]->kind());
    if (!byKind.count(kind)) kindOrder.push_back(kind);
    byKind[kind] += medium[m];
  }
  for (const std::string& k : kindOrder) profiler.record("render/media/" + k, byKind[k], true);
  if (!frame.media.empty()) {
    profiler.record("render/composite", composite, true);
    profiler.counter("media/overlapRays", double(overlap));
  }
  if (!impl_->shadowMedia.empty()) profiler.record("render/surfaces/mediaShadows", mediaShadowMs, true);
  profiler.counter("rays/mediaShadow", double(mediaShadowRays));
  profiler.counter("rays/primary", double(primary));
  profiler.counter("rays/shadow", double(shadow));
  if (horizon) profiler.counter("rays/shadowHorizon", double(horizon));
  profiler.record("render", msSince(renderStart));
  if (impl_->cancelled.load(std::memory_order_relaxed)) return Error("", "", "cancelled");
  return Ok{};
}

void Renderer::cancel() { impl_->cancelled.store(true, std::memory_order_relaxed); }
void Renderer::resetCancel() { impl_->cancelled.store(false, std::memory_order_relaxed); }

}  // namespace nimbus
