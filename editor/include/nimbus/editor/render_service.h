// The editor's render thread. It owns the engine: every change to the scene
// is a command the UI posts, applied by this thread between frames (the
// engine's frame-thread rule, docs/architecture.md), and the UI reads only
// what this thread publishes: the last finished image, the render state,
// the scene's entities, and what it asked for (a pick, a volume's
// histogram). Publishing and taking are a copy under a short lock; the UI
// never waits for a render.
//
// Quality: while the view moves or an edit is in progress (ViewRequest::
// moving) each frame renders at `previewScale` of the size with cheaper
// knobs (no light shafts or media shadow maps, one sample per pixel):
// "preview". When the view is still, one full-size frame with the full
// settings follows ("refining", with the fraction of its tiles done), then
// "final", and the thread sleeps until something changes. A change while
// a full-quality frame renders cancels it (Renderer::cancel: its remaining
// tiles are skipped), so an edit shows at the next preview rather than
// after a full frame that is already out of date.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/profiler.h"
#include "nimbus/engine/renderer.h"

namespace nimbus {

struct ViewRequest {
  int width = 640, height = 360;  // full-quality image size
  double time = 0.0;              // scene time (the camera path, animated media)
  bool flying = false;            // the camera pose below replaces the active camera's
  CameraPose pose;
  bool moving = false;            // preview quality while true
  bool operator==(const ViewRequest& o) const {
    return width == o.width && height == o.height && time == o.time && flying == o.flying && moving == o.moving &&
           (!flying || (pose.position == o.pose.position && pose.rotation == o.pose.rotation));
  }
};

enum class RenderState { Idle, Preview, Refining, Final };
const char* renderStateName(RenderState s);

struct PublishedFrame {
  uint64_t sequence = 0;          // 0: nothing rendered yet
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;       // tone-mapped, row-major, top row first
  RenderState state = RenderState::Idle;
  uint64_t commandsApplied = 0;   // commands applied before this frame was rendered
  double renderMs = 0.0;
  CameraPose camera;              // the active camera's pose in this frame
  std::vector<ProfileEntry> entries;  // the frame's timings
  std::string error;              // a failed render's message
};

struct EntitySummary {
  Entity entity;
  std::string name;
  std::vector<std::string> components;
};

class RenderService {
 public:
  RenderService(std::unique_ptr<Engine> engine, RenderSettings settings, float previewScale = 0.35f);
  ~RenderService();
  RenderService(const RenderService&) = delete;
  RenderService& operator=(const RenderService&) = delete;

  using Command = std::function<void(Engine&)>;
  // Runs `command` on the render thread before the next frame; returns its
  // sequence number (PublishedFrame::commandsApplied reaches it in the first
  // frame that shows it).
  uint64_t post(Command command);
  // The sequence number of the last command posted, and of the last frame published.
  uint64_t posted() const;
  uint64_t published() const;
  // What to render next (posted every UI frame; the thread renders again
  // only when it changed, a command arrived or a refinement is due).
  void setView(const ViewRequest& view);
  // Copies the newest frame into `out` when it is newer than out.sequence.
  bool takeFrame(PublishedFrame& out);
  // The render state now, and the fraction of the current frame's tiles done.
  RenderState state() const { return state_.load(); }
  float progress() const;

  // The first thing under image point (u, v) in [0, 1]^2 of the last frame
  // (0, 0 = top left): answered on the render thread; `done` runs there.
  void pick(float u, float v, std::function<void(const PickHit&)> done);
  // Runs `fn` on the render thread with the world ray through image point
  // (u, v) of the last frame, then renders again (fn may change the scene:
  // the editor's drill aims with it).
  void atRay(float u, float v, std::function<void(Engine&, const Ray&)> fn);
  // The entities and their components, refreshed after commands.
  std::vector<EntitySummary> entities() const;

  // Called on the render thread with every frame it publishes (tests and
  // statistics see each one, also those the UI never takes).
  void observe(std::function<void(const PublishedFrame&)> observer);

  // Blocks until the thread has nothing left to do (commands applied, the
  // last view rendered final) or `timeoutSeconds` pass; for tests and
  // scripts. Returns whether it became idle.
  bool waitIdle(double timeoutSeconds);
  // Full-quality frames stopped because the view or the scene changed
  // while they rendered (post() and setView() cancel them).
  uint64_t refinementsCancelled() const { return cancelled_.load(); }
  // Off: a full-quality frame always finishes (for comparing; on by default).
  void setCancelRefinement(bool on) { cancelOn_.store(on); }

 private:
  void run();
  void refreshEntities();
  void cancelRefinement();

  std::unique_ptr<Engine> engine_;
  RenderSettings settings_;
  float previewScale_;
  std::unique_ptr<Renderer> full_, preview_;

  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_;
  std::vector<std::pair<uint64_t, Command>> commands_;
  uint64_t posted_ = 0;
  ViewRequest view_;
  bool viewChanged_ = false;  // nothing renders before the first setView()
  bool stop_ = false;
  bool busy_ = false;
  PublishedFrame published_;
  std::vector<EntitySummary> entities_;
  struct PickRequest {
    float u, v;
    std::function<void(const PickHit&)> done;
  };
  std::vector<PickRequest> picks_;
  struct RayRequest {
    float u, v;
    std::function<void(Engine&, const Ray&)> fn;
  };
  std::vector<RayRequest> rays_;
  std::function<void(const PublishedFrame&)> observer_;

  std::atomic<RenderState> state_{RenderState::Idle};
  std::atomic<uint64_t> cancelled_{0};
  std::atomic<bool> cancelOn_{true};
  std::thread thread_;
};

}  // namespace nimbus
