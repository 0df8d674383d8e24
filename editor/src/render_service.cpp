#include "nimbus/editor/render_service.h"

#include "nimbus/engine/scene_file.h"

#include <algorithm>
#include <chrono>

#include "nimbus/engine/components.h"
#include "nimbus/engine/image.h"

namespace nimbus {

const char* renderStateName(RenderState s) {
  switch (s) {
    case RenderState::Idle: return "idle";
    case RenderState::Preview: return "preview";
    case RenderState::Refining: return "refining";
    case RenderState::Final: return "final";
  }
  return "?";
}

namespace {

// The preview's knobs: what costs most and changes least between nearby
// views (light shafts, media shadow maps, extra samples) is off.
RenderSettings previewSettings(RenderSettings s) {
  s.lightShafts = LightShafts::Off;
  s.mediaShadows = MediaShadows::Off;
  s.samplesPerPixel = 1;
  return s;
}

}  // namespace

RenderService::RenderService(std::unique_ptr<Engine> engine, RenderSettings settings, float previewScale)
    : engine_(std::move(engine)),
      settings_(settings),
      previewScale_(std::clamp(previewScale, 0.05f, 1.0f)),
      full_(std::make_unique<Renderer>(settings)),
      preview_(std::make_unique<Renderer>(previewSettings(settings))) {
  refreshEntities();
  thread_ = std::thread([this] { run(); });
}

RenderService::~RenderService() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

uint64_t RenderService::post(Command command) {
  uint64_t id;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    id = ++posted_;
    commands_.emplace_back(id, std::move(command));
  }
  cancelRefinement();
  wake_.notify_all();
  return id;
}

uint64_t RenderService::posted() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return posted_;
}

uint64_t RenderService::published() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return published_.sequence;
}

void RenderService::setView(const ViewRequest& view) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (view == view_) return;
    view_ = view;
    viewChanged_ = true;
  }
  cancelRefinement();
  wake_.notify_all();
}

void RenderService::cancelRefinement() {
  // A full-quality frame of a view or scene that is already out of date:
  // stop it, so that the change is seen at the next preview, not after it.
  if (cancelOn_.load() && state_.load() == RenderState::Refining) {
    full_->cancel();
    ++cancelled_;
  }
}

bool RenderService::takeFrame(PublishedFrame& out) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (published_.sequence <= out.sequence) return false;
  out = published_;
  return true;
}

float RenderService::progress() const {
  const RenderState s = state_.load();
  if (s == RenderState::Final) return 1.0f;
  return s == RenderState::Refining ? full_->progress() : preview_->progress();
}

void RenderService::pick(float u, float v, std::function<void(const PickHit&)> done) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    picks_.push_back(PickRequest{u, v, std::move(done)});
  }
  wake_.notify_all();
}

void RenderService::atRay(float u, float v, std::function<void(Engine&, const Ray&)> fn) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    rays_.push_back(RayRequest{u, v, std::move(fn)});
  }
  cancelRefinement();
  wake_.notify_all();
}

void RenderService::observe(std::function<void(const PublishedFrame&)> observer) {
  std::lock_guard<std::mutex> lock(mutex_);
  observer_ = std::move(observer);
}

std::vector<EntitySummary> RenderService::entities() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return entities_;
}

bool RenderService::waitIdle(double timeoutSeconds) {
  std::unique_lock<std::mutex> lock(mutex_);
  return idle_.wait_for(lock, std::chrono::duration<double>(timeoutSeconds), [&] {
    return !busy_ && commands_.empty() && picks_.empty() && rays_.empty() && !viewChanged_ &&
           published_.state == RenderState::Final;
  });
}

void RenderService::refreshEntities() {
  // Render thread (or the constructor, before it starts).
  std::vector<EntitySummary> list;
  const Registry& r = engine_->registry();
  for (Entity e : r.entities()) {
    EntitySummary s;
    s.entity = e;
    if (const Name* n = r.tryGet<Name>(e)) s.name = n->value;
    bool any = false;
    for (std::string_view c : r.componentNames(e)) {
      any = true;
      if (c != Name::kName && c != SceneSources::kName) s.components.emplace_back(c);
    }
    if (any) list.push_back(std::move(s));  // (the editor empties a removed entity; its index stays taken)
  }
  std::lock_guard<std::mutex> lock(mutex_);
  entities_ = std::move(list);
}

void RenderService::run() {
  uint64_t frameIndex = 0, applied = 0;
  bool refinePending = false;
  FrameDescription last;
  Renderer* lastRenderer = nullptr;
  Profiler profiler;
  for (;;) {
    std::vector<std::pair<uint64_t, Command>> commands;
    std::vector<PickRequest> picks;
    std::vector<RayRequest> rays;
    ViewRequest view;
    bool changed;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (commands_.empty() && picks_.empty() && rays_.empty() && !viewChanged_ && !refinePending) {
        busy_ = false;
        idle_.notify_all();
      }
      wake_.wait(lock, [&] { return stop_ || !commands_.empty() || !picks_.empty() || !rays_.empty() || viewChanged_ || refinePending; });
      if (stop_) return;
      busy_ = true;
      commands.swap(commands_);
      picks.swap(picks_);
      rays.swap(rays_);
      view = view_;
      changed = viewChanged_ || !commands.empty();
      viewChanged_ = false;
    }
    for (auto& [id, command] : commands) {
      command(*engine_);
      applied = id;
    }
    if (!commands.empty()) refreshEntities();

    if (changed || refinePending) {
      // A change gets a preview first (feedback within one fast frame);
      // a still view then gets one full-quality frame.
      const bool preview = changed;
      refinePending = preview && !view.moving;
      Renderer& renderer = preview ? *preview_ : *full_;
      if (!preview) full_->resetCancel();  // from here on, a change cancels this frame (cancelRefinement)
      state_.store(preview ? RenderState::Preview : RenderState::Refining);
      const float scale = preview ? previewScale_ : 1.0f;
      const int w = std::max(8, int(float(view.width) * scale)), h = std::max(8, int(float(view.height) * scale));
      const auto start = std::chrono::steady_clock::now();
      profiler.beginFrame(frameIndex, view.time);
      const FrameTime ft{frameIndex, view.time, 0.0};
      engine_->update(ft, profiler);
      if (view.flying) {
        Registry& r = engine_->registry();
        const Entity cam = r.view<Camera, Transform>().front();
        if (cam.valid()) {
          Transform& t = r.get<Transform>(cam);
          t.position = view.pose.position;
          t.rotation = view.pose.rotation;
        }
      }
      CameraPose cameraPose;
      {
        const Registry& r = engine_->registry();
        const Entity cam = r.view<Camera, Transform>().front();
        if (cam.valid()) cameraPose = CameraPose{r.get<Transform>(cam).position, r.get<Transform>(cam).rotation};
      }
      engine_->prepareView(ft, w, h, profiler);
      FrameDescription frame = engine_->extract(ft, w, h, profiler);
      FrameImage image;
      const Status rendered = renderer.render(frame, image, profiler);
      profiler.endFrame();
      ++frameIndex;
      if (!preview && !rendered && rendered.error().diagnostics().front().message == "cancelled") {
        state_.store(RenderState::Preview);  // what is on screen; a refinement follows the change
        continue;
      }
      PublishedFrame out;
      out.width = image.width;
      out.height = image.height;
      out.rgb = toneMap(image);
      out.state = preview ? RenderState::Preview : RenderState::Final;
      out.commandsApplied = applied;
      out.camera = cameraPose;
      out.renderMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      if (const FrameProfile* p = profiler.lastFrame()) out.entries = p->entries;
      if (!rendered) out.error = rendered.error().format();
      last = std::move(frame);
      lastRenderer = &renderer;
      state_.store(out.state == RenderState::Final ? RenderState::Final : RenderState::Preview);
      std::lock_guard<std::mutex> lock(mutex_);
      out.sequence = published_.sequence + 1;
      if (observer_) observer_(out);
      published_ = std::move(out);
    }
    for (RayRequest& q : rays) {
      if (!last.hasCamera) continue;
      const CameraView& cam = last.camera;
      q.fn(*engine_, Ray{cam.position, cam.basis().direction(q.u * float(cam.width), q.v * float(cam.height))});
      std::lock_guard<std::mutex> lock(mutex_);
      viewChanged_ = true;  // what fn changed is rendered next
    }
    for (PickRequest& p : picks) {
      PickHit hit;
      if (lastRenderer && last.hasCamera)
        hit = lastRenderer->pick(last, p.u * float(last.camera.width), p.v * float(last.camera.height));
      p.done(hit);
    }
  }
}

}  // namespace nimbus
