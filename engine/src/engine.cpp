#include "nimbus/engine/engine.h"

#include "nimbus/engine/check.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/homogeneous_medium.h"

namespace nimbus {

namespace {

void cameraPathSystem(Registry& registry, const FrameTime& time, Profiler&) {
  registry.view<CameraPath, Transform>().each([&](Entity, CameraPath& path, Transform& t) {
    if (!path.curve) return;
    const CameraPose pose = path.curve->evaluate(time.seconds);
    t.position = pose.position;
    t.rotation = pose.rotation;
  });
}

void extractCamera(const Registry& registry, FrameDescription& frame, Profiler&) {
  const Entity e = registry.view<Camera, Transform>().front();
  if (!e.valid()) return;
  const Camera& c = registry.get<Camera>(e);
  const Transform& t = registry.get<Transform>(e);
  frame.hasCamera = true;
  frame.camera.position = t.position;
  frame.camera.rotation = glm::normalize(t.rotation);
  frame.camera.verticalFovRadians = glm::radians(c.verticalFovDegrees);
  frame.camera.nearPlane = c.nearPlane;
  frame.camera.farPlane = c.farPlane;
}

void extractLights(const Registry& registry, FrameDescription& frame, Profiler&) {
  if (const Entity e = registry.view<Sun>().front(); e.valid()) {
    const Sun& s = registry.get<Sun>(e);
    frame.sun.present = true;
    frame.sun.directionToSun = glm::normalize(s.direction);
    frame.sun.irradiance = s.color * s.intensity;
    frame.sun.angularRadius = glm::radians(0.5f * s.angularDiameterDegrees);
  }
  if (const Entity e = registry.view<Sky>().front(); e.valid()) {
    const Sky& s = registry.get<Sky>(e);
    frame.sky = SkyModel(s.zenithColor, s.horizonColor, s.groundColor, s.intensity, s.sunGlow, frame.sun);
  }
}

void extractMeshes(const Registry& registry, FrameDescription& frame, Profiler&) {
  registry.view<Mesh>().each([&](Entity e, const Mesh& m) {
    if (!m.asset || m.asset->instances.empty()) return;
    const Transform* t = registry.tryGet<Transform>(e);
    frame.meshes.push_back(MeshDraw{m.asset, t ? t->matrix() : mat4(1.0f), e.index});
  });
}

void extractHomogeneousMedia(const Registry& registry, FrameDescription& frame, Profiler&) {
  registry.view<HomogeneousMedium>().each([&](Entity e, const HomogeneousMedium& m) {
    if (m.sigmaT <= 0.0f && m.emission == vec3(0.0f)) return;  // contributes nothing
    const Transform* t = registry.tryGet<Transform>(e);
    const mat4 matrix = t ? t->matrix() : mat4(1.0f);
    if (std::abs(glm::determinant(matrix)) < 1.0e-20f) return;  // degenerate box: no volume
    frame.media.push_back(std::make_unique<HomogeneousBoxMedium>(matrix, m));
    frame.media.back()->setEntity(e.index);
  });
}

// A frame with only its time and image size (extractors and preparers that
// cull by the view frustum need the size first).
FrameDescription emptyFrame(const FrameTime& time, int width, int height) {
  FrameDescription frame;
  frame.frameIndex = time.frameIndex;
  frame.time = time.seconds;
  frame.camera.width = width;
  frame.camera.height = height;
  return frame;
}

}  // namespace

Engine::Engine(Registry registry) : registry_(std::move(registry)) {
  systems_.add<CameraPath, Transform>("cameraPath", cameraPathSystem);
  addExtractor("camera", extractCamera);
  addExtractor("lights", extractLights);
  addExtractor("meshes", extractMeshes);
  addExtractor("homogeneousMedium", extractHomogeneousMedia);
}

void Engine::addExtractor(std::string name, Extractor fn) { extractors_.emplace_back(std::move(name), std::move(fn)); }

std::vector<std::string> Engine::extractorNames() const {
  std::vector<std::string> out;
  for (const auto& [name, fn] : extractors_) out.push_back(name);
  return out;
}

std::vector<ModuleReport> Engine::moduleReports() const {
  std::vector<ModuleReport> out;
  for (const auto& m : modules_) out.push_back(m->report());
  return out;
}

void Engine::update(const FrameTime& time, Profiler& profiler) {
  systems_.run(registry_, time, profiler);
  preparedWidth_ = preparedHeight_ = 0;
}

void Engine::prepareView(const FrameTime& time, int width, int height, Profiler& profiler) {
  Profiler::Scope scope(profiler, "view");
  FrameDescription view = emptyFrame(time, width, height);
  extractCamera(registry_, view, profiler);
  extractLights(registry_, view, profiler);
  for (const Preparer& p : preparers_) {
    const std::string key = "view/" + p.name;
    if (!p.hasWork(registry_)) {
      profiler.recordNotRun(key);
      continue;
    }
    Profiler::Scope s(profiler, key);
    p.fn(registry_, view, profiler);
  }
  preparedWidth_ = width;
  preparedHeight_ = height;
}

FrameDescription Engine::extract(const FrameTime& time, int width, int height, Profiler& profiler) const {
  NIMBUS_CHECK_MSG(preparers_.empty() || (preparedWidth_ == width && preparedHeight_ == height),
                   "Engine::extract at " + std::to_string(width) + "x" + std::to_string(height) +
                       " without prepareView() at that size since the last update");
  Profiler::Scope scope(profiler, "extract");
  FrameDescription frame = emptyFrame(time, width, height);
  for (const auto& [name, fn] : extractors_) fn(registry_, frame, profiler);
  return frame;
}

double Engine::pathStart() const {
  double t = INFINITY;
  registry_.view<CameraPath>().each([&](Entity, const CameraPath& p) {
    if (p.curve) t = std::min(t, p.curve->startTime());
  });
  return std::isfinite(t) ? t : 0.0;
}

double Engine::pathEnd() const {
  double t = -INFINITY;
  registry_.view<CameraPath>().each([&](Entity, const CameraPath& p) {
    if (p.curve) t = std::max(t, p.curve->endTime());
  });
  return std::isfinite(t) ? t : 0.0;
}

}  // namespace nimbus
