#include "nimbus/editor/viewer.h"

#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_stdlib.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "nimbus/clouds/cloud.h"
#include "nimbus/editor/document.h"
#include "nimbus/editor/render_service.h"
#include "nimbus/editor/tf_edit.h"
#include "nimbus/engine/atomic_file.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/image.h"
#include "nimbus/media/preintegration.h"
#include "nimbus/volumes/erosion.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

void errorCallback(int code, const char* message) { std::fprintf(stderr, "nimbus-editor: GLFW error %d: %s\n", code, message); }

vec3 forwardOf(float yaw, float pitch) {
  return vec3(std::sin(yaw) * std::cos(pitch), std::sin(pitch), -std::cos(yaw) * std::cos(pitch));
}

// What the render thread tells the UI about the selected volume actor:
// filled by commands run there, read by the UI under the lock.
struct VolumeView {
  std::mutex mutex;
  bool ready = false;
  uint32_t entity = 0;
  Histogram histogram;
  TransferFunction tf;
  Classification classification = Classification::PreintegratedExact;
  // The pre-integration table of the current function (unit length), as
  // RGB: fast while dragging, exact when the drag ends (paper 001).
  std::vector<uint8_t> table;
  int tableSize = 0;
  bool tableExact = false;
};

// The selected cloud's density histogram (over [0, max density]), computed
// once per cloud on the render thread.
struct CloudView {
  std::mutex mutex;
  bool ready = false;
  uint32_t entity = 0;
  Histogram histogram;
};

std::vector<uint8_t> tableImage(const TransferFunction& tf, double lo, double hi, int n, bool exact) {
  PreintegrationParams p;
  p.resolution = n;
  p.valueMin = lo;
  p.valueMax = hi;
  p.method = exact ? PreintegrationMethod::Exact : PreintegrationMethod::Fast;
  const PreintegrationTable2D t = PreintegrationTable2D::build(tf, p, 1.0);
  std::vector<uint8_t> rgb(size_t(n) * size_t(n) * 3);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const PreintegratedSample& e = t.entry(i, n - 1 - j);  // s_b up
      for (int c = 0; c < 3; ++c)
        rgb[(size_t(j) * size_t(n) + size_t(i)) * 3 + size_t(c)] =
            uint8_t(std::clamp(toneMapChannel(e.color[c], 1.0f), 0.0f, 1.0f) * 255.0f + 0.5f);
    }
  return rgb;
}

// The selected entity's components, copied by the render thread for the
// inspector. An edit makes a new copy (the old one stays with the undo
// step), checks it by the scene format's own parser (applyComponentEdit)
// and posts it back whole; the render thread replaces the entity's
// components with it. Copies are never changed once made, so both threads
// may read them.
struct InspectorView {
  std::mutex mutex;
  bool ready = false;
  uint32_t entity = 0;
  std::shared_ptr<const Registry> copy;
  std::string error;  // of an edit the render thread applied (adding a component)
};

// A fresh registry holding a copy of entity e's components (as its only entity).
std::shared_ptr<Registry> copyEntity(const Registry& from, Entity e, const SceneSchema& schema) {
  auto copy = std::make_shared<Registry>();
  copyComponents(from, e, *copy, copy->create(), schema);
  return copy;
}
Entity onlyEntity(const Registry& copy) { return copy.entities().front(); }

// Units of the members the inspector shows, by member name (the scene
// format's; docs/scene-format.md).
const char* unitOf(const std::string& key, const std::string& member) {
  static const std::map<std::string, const char*> units = {
      {"position", "m"}, {"scale", "x"}, {"fov", "deg, vertical"}, {"near", "m"}, {"far", "m"},
      {"angularDiameterDegrees", "deg"}, {"intensity", "W/m^2 per unit colour"}, {"sigmaT", "1/m"},
      {"emission", "radiance/m"}, {"step", "voxels"}, {"unitDistance", "m; 0 = one voxel"},
      {"earlyTermination", "transmittance"}, {"pixelError", "px"}, {"tileSize", "cells"},
      {"clampAboveTerrain", "m"}, {"tableValues", "entries"}, {"tableLengths", "entries"},
      {"tableResolution", "entries"}, {"accuracy", "c"}, {"minimumAccuracy", "C"}, {"offset", "m, volume space"},
      {"lmipThreshold", "data value"}, {"roiThreshold", "data value"}, {"value", "data value"},
      {"snowLine", "height fraction"}, {"rockSlope", "slope"}, {"densityThreshold", "of max density"}};
  if (key == "cloud" && member == "extinction") return "1/m at max density";
  if (key == "volumeActor" && member == "emission") return "x, unshaded brightness";
  if (key == "sky" && member == "intensity") return "x";
  if (key == "groundFog" && member == "extinction") return "1/m at the ground";
  auto it = units.find(member);
  return it == units.end() ? "" : it->second;
}

// Colour-valued members (drawn with a colour picker).
bool isColour(const std::string& member, const std::string& parent) {
  return member.find("olor") != std::string::npos || parent == "material";
}

struct Snapshot {
  uint32_t entity = 0;
  std::shared_ptr<const Registry> copy;  // the entity's components (null: not loaded)
  std::optional<SceneDocument> document;
  bool hasTf = false;
  TfEditModel tf;
  std::vector<CameraKeyframe> keys;
};

class Editor {
 public:
  Editor(GLFWwindow* window, std::unique_ptr<Engine> engine, const ViewerOptions& options)
      : window_(window), options_(options), service_(std::move(engine), options.render, options.previewScale) {
    if (!options.sceneFile.empty()) {
      Result<SceneDocument> d = SceneDocument::open(options.sceneFile);
      if (d)
        document_ = std::move(*d);
      else
        message_ = d.error().format();
    } else {
      document_ = SceneDocument::builtin(options.builtinName);
    }
    sceneSaveAs_ = options.sceneFile.empty() ? options.builtinName + ".scene.json" : options.sceneFile;
    schema_ = options.schema;
    service_.setCancelRefinement(options.cancelRefinement);
    if (!options.sceneFile.empty() && !std::filesystem::path(options.sceneFile).parent_path().empty())
      sceneDir_ = std::filesystem::path(options.sceneFile).parent_path();
    if (document_) {
      uint32_t bound = 0;
      for (const EntitySummary& e : service_.entities()) bound = std::max(bound, e.entity.index + 1);
      document_->setLoadedEntityCount(bound);
    }
    glGenTextures(2, textures_);
    for (GLuint t : textures_) {
      glBindTexture(GL_TEXTURE_2D, t);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    }
    if (!options.script.empty()) {
      std::ifstream in(options.script);
      if (!in) {
        scriptFailed("cannot read the script " + options.script);
      } else {
        for (std::string line; std::getline(in, line);) script_.push_back(line);
      }
      scripted_ = true;
    }
    renderScale_ = std::clamp(options.renderScale, 0.05f, 1.0f);
    pathFile_ = "path.json";
    tfFile_ = "transfer-function.json";
  }
  ~Editor() { glDeleteTextures(2, textures_); }

  // One UI frame; false when the editor should close.
  bool frame();
  int exitCode() const { return exitCode_; }
  void writeStats() const;

 private:
  // ---- operations shared by the panels and the script
  void select(Entity e);
  void pickAt(float u, float v);
  void applyTf(bool dragging);
  void report(const Status& s) {
    if (!s) {
      message_ = s.error().format();
      std::fprintf(stderr, "nimbus-editor: %s\n", message_.c_str());
    }
  }
  // Applies a model edit's outcome: on success the undo step and the new
  // function for the render thread, else the message. True on success.
  template <class Edit>
  bool tfEdit(Edit&& edit, bool dragging = false) {
    Snapshot before = snapshot();
    const Status s = edit(tf_);
    if (s) {
      pushUndo(std::move(before));
      applyTf(dragging);
    }
    report(s);
    return s.ok();
  }
  void startFlying() {
    if (flying_) return;
    flying_ = true;
    position_ = frame_.camera.position;
    const vec3 f = frame_.camera.rotation * vec3(0, 0, -1);
    yaw_ = std::atan2(f.x, -f.z);
    pitch_ = std::asin(std::clamp(f.y, -1.0f, 1.0f));
  }
  CameraPose pose() const { return CameraPose{position_, lookAtRotation(position_, position_ + forwardOf(yaw_, pitch_))}; }
  void recordKey();
  Status savePath(const std::string& file);
  Status saveTf(const std::string& file);
  Status loadTf(const std::string& file);
  Status saveScene(const std::string& file);
  std::string entityName(Entity e) const;
  void pushUndo();
  void pushUndo(Snapshot s);
  void undo();
  void redo();
  Snapshot snapshot() const;
  void restore(const Snapshot& s);
  // ---- the inspector's edits (every component, through the scene format)
  bool takeCopy();  // the selected entity's copy, once the render thread sent it
  void followCopy();  // the panels follow a new copy
  void requestVolumeView(Entity e);
  void takeAddedEntity();
  bool drillAt(float u, float v);
  // The selected editable actor's eroded voxels to a volume file (default:
  // beside the scene, <scene>.<entity>.eroded.nrrd), written on the render
  // thread between frames; once written (takeSavedVoxels), the actor loads
  // from it, its value range kept, so a saved scene holds the erosion.
  void saveVoxels(const std::string& file);
  void takeSavedVoxels();
  void refreshMembers();
  // Changes the selected entity's component `key` by `members` (null
  // removes it): checked on a new copy, then posted and recorded for saving.
  bool editComponent(const std::string& key, const nlohmann::ordered_json& members);
  void addComponent(const std::string& key);
  void editOnRenderThread(const std::string& key, const nlohmann::ordered_json& members, bool merge);
  void addEntity();
  void removeEntity();
  // Posts `copy` as entity e's components; `dragging`: the fast table.
  uint64_t postCopy(Entity e, std::shared_ptr<const Registry> copy, bool dragging = false);
  bool drawMember(const std::string& key, const std::string& name, const std::string& pointer,
                  nlohmann::ordered_json& value, const std::string& parent);

  // ---- panels
  void drawViewport(float width, float height);
  void drawScenePanel();
  void drawInspector();
  void drawTfPanel();
  void drawCloudPanel();
  void drawPathPanel();
  void drawPerfPanel();
  void handleInput(double dt);
  bool runScript();
  void scriptFailed(const std::string& why) {
    std::fprintf(stderr, "nimbus-editor: script: %s\n", why.c_str());
    exitCode_ = 1;
    quit_ = true;
  }

  GLFWwindow* window_;
  ViewerOptions options_;
  RenderService service_;
  std::optional<SceneDocument> document_;
  GLuint textures_[2] = {0, 0};  // frame, table
  PublishedFrame frame_;
  uint64_t uiFrames_ = 0, missedUiFrames_ = 0;
  Clock::time_point lastUiFrame_ = Clock::now();
  std::deque<float> renderMs_, uiMs_;
  std::string message_;

  // camera
  bool flying_ = false, orbit_ = false;
  vec3 position_{0.0f}, orbitTarget_{0.0f};
  float yaw_ = 0.0f, pitch_ = 0.0f, speed_ = 10.0f, orbitDistance_ = 5.0f;
  bool moving_ = false;
  double time_ = 0.0;
  bool playing_ = false;
  float playSpeed_ = 1.0f;
  float renderScale_ = 0.5f;
  int viewWidth_ = 640, viewHeight_ = 360;

  // selection and transfer function
  Entity selected_;
  bool selectedIsVolume_ = false;
  std::shared_ptr<VolumeView> volume_ = std::make_shared<VolumeView>();
  std::shared_ptr<InspectorView> inspector_ = std::make_shared<InspectorView>();
  const SceneSchema* schema_ = nullptr;
  std::filesystem::path sceneDir_ = ".";  // resolves the paths in edits
  std::shared_ptr<const Registry> copy_;  // the selected entity's components (null until they arrive)
  std::map<std::string, nlohmann::ordered_json> members_;  // copy_'s, as the writers give them
  std::map<std::string, MemberRule> rules_;                // by pointer, from the parser
  std::optional<Snapshot> armed_;  // the undo step of a drag, pushed at its first change
  std::string addKey_;
  // An added entity: (generation << 32 | index) + 1 once made, 0 before.
  std::shared_ptr<std::atomic<uint64_t>> addedEntity_ = std::make_shared<std::atomic<uint64_t>>(0);
  std::optional<Snapshot> addedBefore_;
  vec3 addedAt_{0.0f};
  bool volumeRequested_ = false;
  bool cloudRequested_ = false;
  std::shared_ptr<CloudView> cloud_ = std::make_shared<CloudView>();
  bool waitingAdd_ = false;
  bool drill_ = false;
  float drillRadiusMm_ = 3.0f;
  Clock::time_point lastDrill_ = Clock::now();
  std::shared_ptr<std::atomic<uint64_t>> drilled_ = std::make_shared<std::atomic<uint64_t>>(0);  // burrs the drill submitted
  struct VoxelSave {  // filled by the render thread
    std::mutex mutex;
    bool done = false;
    Status status = Ok{};
    std::pair<float, float> range{0.0f, 1.0f};
    float emptyValue = 0.0f;
    Entity entity;  // the actor saved
  };
  std::shared_ptr<VoxelSave> voxelSave_;  // the save in progress
  bool voxelWaiting_ = false;              // the script waits for it
  std::filesystem::path voxelFile_;
  bool undoIfFailed_ = false;  // the render thread's edit: undo its step unless it succeeds
  std::map<std::string, nlohmann::ordered_json> sources_;  // copy_'s sources as loaded, by component
  bool volumeLoaded_ = false;
  TfEditModel tf_;
  OpacityScale opacityScale_;
  bool logHistogram_ = true;
  int dragPoint_ = -1;
  bool windowLeveling_ = false;
  std::string tfFile_, pathFile_, sceneSaveAs_;
  bool overwriteChanged_ = false;

  // path
  std::vector<CameraKeyframe> keys_;
  bool recordContinuously_ = false;
  float recordRate_ = 2.0f;
  double lastRecord_ = -1e9;
  double recordClock_ = 0.0;

  // undo
  std::vector<Snapshot> undo_, redo_;

  // edit latency: posted command id -> when
  struct PendingEdit {
    uint64_t id;
    Clock::time_point posted;
    bool previewSeen = false;
  };
  std::vector<PendingEdit> pendingEdits_;
  std::vector<double> previewLatencyMs_, finalLatencyMs_;
  // Refinement: from the last change (a new view or an edit) to its final frame.
  Clock::time_point lastChange_ = Clock::now();
  bool lastChangeWasView_ = true;
  ViewRequest lastView_;
  std::vector<double> refineMs_, uiMsWhileRendering_;

  // script
  bool scripted_ = false, quit_ = false, askQuit_ = false, screenshotNow_ = false;
  std::vector<std::string> script_;
  std::string screenshotFile_;
  size_t scriptLine_ = 0;
  std::optional<Clock::time_point> waitStart_;
  bool waitingPick_ = false;
  std::shared_ptr<std::optional<PickHit>> pickResult_ = std::make_shared<std::optional<PickHit>>();
  int exitCode_ = 0;
};

void Editor::select(Entity e) {
  selected_ = e;
  selectedIsVolume_ = false;
  volumeLoaded_ = false;
  for (const EntitySummary& s : service_.entities())
    if (s.entity == e)
      for (const std::string& c : s.components)
        if (c == VolumeActor::kName) selectedIsVolume_ = true;
  {
    std::lock_guard<std::mutex> lock(volume_->mutex);
    volume_->ready = false;
  }
  copy_.reset();
  members_.clear();
  {
    std::lock_guard<std::mutex> lock(inspector_->mutex);
    inspector_->ready = false;
  }
  if (schema_)
    service_.post([view = inspector_, e, schema = schema_](Engine& engine) {
      std::shared_ptr<const Registry> copy = copyEntity(engine.registry(), e, *schema);
      std::lock_guard<std::mutex> lock(view->mutex);
      view->entity = e.index;
      view->copy = std::move(copy);
      view->error.clear();
      view->ready = true;
    });
  volumeRequested_ = false;
  cloudRequested_ = false;
  if (selectedIsVolume_) requestVolumeView(e);
}

void Editor::requestVolumeView(Entity e) {
  volumeRequested_ = true;
  // The histogram, computed once per volume here (on the render thread),
  // over the data's full range.
  service_.post([view = volume_, e](Engine& engine) {
    const VolumeActor* a = engine.registry().tryGet<VolumeActor>(e);
    if (!a || !a->grid || !a->transferFunction) return;
    Histogram h = computeHistogram(*a->grid, 256, a->grid->minValue(), a->grid->maxValue());
    std::vector<uint8_t> table = tableImage(*a->transferFunction, a->grid->minValue(), a->grid->maxValue(), 96, true);
    std::lock_guard<std::mutex> lock(view->mutex);
    view->entity = e.index;
    view->histogram = std::move(h);
    view->tf = *a->transferFunction;
    view->classification = a->classification;
    view->table = std::move(table);
    view->tableSize = 96;
    view->tableExact = true;
    view->ready = true;
  });
}

void Editor::pickAt(float u, float v) {
  *pickResult_ = std::nullopt;
  waitingPick_ = true;
  service_.pick(u, v, [result = pickResult_](const PickHit& hit) { *result = hit; });
}

// A burr of the drill where the ray through (u, v) meets the selected
// actor's material (its first isosurface, or where its opacity starts).
// The eroded voxels are the actor's own, saved with saveVoxels.
bool Editor::drillAt(float u, float v) {
  if (!copy_ || !copy_->has<VolumeActor>(onlyEntity(*copy_)) || !copy_->get<VolumeActor>(onlyEntity(*copy_)).edits) {
    message_ = "the drill needs an editable volume actor selected (inspector: volumeActor, editable)";
    return false;
  }
  const float radius = drillRadiusMm_ * 0.001f;
  service_.atRay(u, v, [e = selected_, radius, done = drilled_](Engine& engine, const Ray& ray) {
    Registry& r = engine.registry();
    VolumeActor* a = r.tryGet<VolumeActor>(e);
    if (!a || !a->edits) return;
    const Transform* t = r.tryGet<Transform>(e);
    if (const std::optional<vec3> hit = firstHit(*a, t ? t->matrix() : mat4(1.0f), ray))
      if (a->edits->submit(Burr{*hit, radius, 0.3f * radius, 0.5f})) done->fetch_add(1);
  });
  return true;
}

void Editor::saveVoxels(const std::string& file) {
  if (!copy_ || !copy_->has<VolumeActor>(onlyEntity(*copy_)) || !copy_->get<VolumeActor>(onlyEntity(*copy_)).edits) {
    message_ = "saving voxels needs an editable volume actor selected";
    return;
  }
  if (copy_->get<VolumeActor>(onlyEntity(*copy_)).erosionPath) {
    // Its voxels at any time are the path's (rewound when time goes back):
    // saved, they would be eroded by the path again.
    message_ = "this actor follows a scripted erosion path, which gives its voxels at any time: save the scene instead";
    return;
  }
  if (!options_.saveVoxels || voxelSave_) return;
  std::filesystem::path target = file;
  if (target.empty()) {
    std::string entity = entityName(selected_);
    for (char& ch : entity)
      if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '-';
    const std::filesystem::path scene = document_ && document_->hasFile() ? document_->file() : std::filesystem::path(sceneSaveAs_);
    target = sceneDir_ / (scene.filename().string().substr(0, scene.filename().string().find('.')) + "." + entity + ".eroded.nrrd");
  } else if (target.is_relative()) {
    target = sceneDir_ / target;
  }
  voxelFile_ = target;
  voxelSave_ = std::make_shared<VoxelSave>();
  voxelSave_->entity = selected_;
  message_ = "saving the eroded voxels to " + target.string() + " ...";
  service_.post([e = selected_, target, write = options_.saveVoxels, result = voxelSave_](Engine& engine) {
    Status status = Ok{};
    VolumeActor* a = engine.registry().tryGet<VolumeActor>(e);
    std::pair<float, float> range{0.0f, 1.0f};
    float empty = 0.0f;
    if (!a || !a->edits) {
      status = Error(target.string(), "", "the actor is no longer editable");
    } else {
      a->edits->apply();  // the burrs submitted so far, as the next frame would
      const VolumeGrid& g = *a->edits->grid();
      range = a->valueRange ? *a->valueRange : std::make_pair(g.minValue(), g.maxValue());
      empty = a->edits->emptyValue();
      // Written beside the file, then renamed over it: a failed write loses nothing.
      std::filesystem::path partial = target;
      partial += ".partial";
      status = write(g, partial);
      std::error_code ec;
      if (status) std::filesystem::rename(partial, target, ec);
      if (status && ec) status = Error(target.string(), "", "cannot replace the file: " + ec.message());
      if (!status) std::filesystem::remove(partial, ec);
    }
    std::lock_guard<std::mutex> lock(result->mutex);
    result->status = status;
    result->range = range;
    result->emptyValue = empty;
    result->done = true;
  });
}

void Editor::takeSavedVoxels() {
  if (!voxelSave_) return;
  {
    std::lock_guard<std::mutex> lock(voxelSave_->mutex);
    if (!voxelSave_->done) return;
  }
  if (!voxelSave_->status) {
    report(voxelSave_->status);
    voxelSave_.reset();
    return;
  }
  // The edit below is the saved actor's, made from its copy: select it
  // again if the selection moved, and wait (UI frames) for its copy.
  if (!(selected_ == voxelSave_->entity)) select(voxelSave_->entity);
  if (!takeCopy()) return;
  const std::shared_ptr<VoxelSave> save = std::move(voxelSave_);
  // The actor now loads from the saved voxels (what the scene will say),
  // with the fixed range and empty value of the data it was made from.
  std::error_code ec;
  std::filesystem::path relative = std::filesystem::relative(voxelFile_, sceneDir_, ec);
  if (ec || relative.empty()) relative = voxelFile_;
  editOnRenderThread(VolumeActor::kName,
                     {{"volume", relative.generic_string()},
                      {"editable", true},
                      {"emptyValue", save->emptyValue},
                      {"valueRange", {save->range.first, save->range.second}}},
                     true);
  message_ = "saved the eroded voxels to " + voxelFile_.string() + "; the actor loads from them (save the scene to keep it)";
}

uint64_t Editor::postCopy(Entity e, std::shared_ptr<const Registry> copy, bool dragging) {
  const uint64_t id = service_.post([e, copy, dragging, schema = schema_, view = volume_](Engine& engine) {
    Registry& r = engine.registry();
    if (!r.alive(e) || !schema) return;
    copyComponents(*copy, onlyEntity(*copy), r, e, *schema);
    VolumeActor* a = r.tryGet<VolumeActor>(e);
    if (!a || !a->transferFunction || !a->grid) return;
    // Paper 001: the fast table while dragging, the exact one when it ends.
    if (dragging && a->classification == Classification::PreintegratedExact)
      a->classification = Classification::PreintegratedFast;
    std::vector<uint8_t> table = tableImage(*a->transferFunction, a->grid->minValue(), a->grid->maxValue(), 96, !dragging);
    std::lock_guard<std::mutex> lock(view->mutex);
    if (view->entity != e.index) return;
    view->table = std::move(table);
    view->tableExact = !dragging;
  });
  pendingEdits_.push_back(PendingEdit{id, Clock::now()});
  lastChange_ = Clock::now();
  lastChangeWasView_ = false;
  return id;
}

void Editor::applyTf(bool dragging) {
  Result<TransferFunction> built = tf_.build();
  if (!built) {
    report(built.error());
    return;
  }
  if (!copy_ || !schema_) return;
  std::shared_ptr<Registry> copy = copyEntity(*copy_, onlyEntity(*copy_), *schema_);
  VolumeActor* a = copy->tryGet<VolumeActor>(onlyEntity(*copy));
  if (!a) return;
  a->transferFunction = std::make_shared<const TransferFunction>(*built);
  copy_ = copy;
  postCopy(selected_, copy_, dragging);
  if (document_) document_->setTransferFunction(selected_.index, *built, entityName(selected_));
}

std::string Editor::entityName(Entity e) const {
  for (const EntitySummary& s : service_.entities())
    if (s.entity == e) return s.name;
  return "";
}

Snapshot Editor::snapshot() const {
  return Snapshot{selected_.index, copy_, document_, volumeLoaded_, tf_, keys_};
}

void Editor::restore(const Snapshot& s) {
  keys_ = s.keys;
  document_ = s.document;
  if (!s.copy) return;
  Entity e;
  for (const EntitySummary& x : service_.entities())
    if (x.entity.index == s.entity) e = x.entity;
  if (!e.valid() && selected_.index == s.entity) e = selected_;
  if (!e.valid()) {  // an entity emptied (removed) is not listed: its handle is index and generation 0 or later
    e.index = s.entity;
    e.generation = selected_.index == s.entity ? selected_.generation : 0;
  }
  postCopy(e, s.copy);
  if (s.entity == selected_.index) {
    copy_ = s.copy;
    followCopy();
    if (s.hasTf && volumeLoaded_) tf_ = s.tf;
  }
}

void Editor::pushUndo() { pushUndo(snapshot()); }

void Editor::pushUndo(Snapshot s) {
  undo_.push_back(std::move(s));
  if (undo_.size() > 256) undo_.erase(undo_.begin());
  redo_.clear();
}

void Editor::undo() {
  if (undo_.empty()) return;
  Snapshot now = snapshot();
  now.entity = undo_.back().entity;  // the same entity's state, for redo
  if (now.entity != selected_.index) now.copy.reset();
  redo_.push_back(std::move(now));
  restore(undo_.back());
  undo_.pop_back();
}

void Editor::redo() {
  if (redo_.empty()) return;
  Snapshot now = snapshot();
  now.entity = redo_.back().entity;
  if (now.entity != selected_.index) now.copy.reset();
  undo_.push_back(std::move(now));
  restore(redo_.back());
  redo_.pop_back();
}

bool Editor::takeCopy() {
  if (copy_) return true;
  if (!selected_.valid() || !schema_) return false;
  std::lock_guard<std::mutex> lock(inspector_->mutex);
  if (!inspector_->ready || inspector_->entity != selected_.index) return false;
  const std::string error = inspector_->error;
  inspector_->error.clear();
  copy_ = inspector_->copy;
  if (undoIfFailed_) {
    undoIfFailed_ = false;
    if (!error.empty() && !undo_.empty()) {  // the edit changed nothing: neither may the document
      document_ = undo_.back().document;
      undo_.pop_back();
    }
  }
  if (!error.empty()) {
    message_ = error;
    std::fprintf(stderr, "nimbus-editor: %s\n", error.c_str());
  }
  followCopy();
  return true;
}

void Editor::followCopy() {
  refreshMembers();
  const bool isCloud = copy_ && copy_->has<Cloud>(onlyEntity(*copy_));
  if (isCloud && !cloudRequested_) {
    cloudRequested_ = true;
    {
      std::lock_guard<std::mutex> lock(cloud_->mutex);
      cloud_->ready = false;
    }
    service_.post([view = cloud_, e = selected_](Engine& engine) {
      const Cloud* c = engine.registry().tryGet<Cloud>(e);
      if (!c || !c->field) return;
      Histogram h = computeHistogram(c->field->density(), 128, 0.0, std::max(1e-6f, c->field->maxDensity()));
      std::lock_guard<std::mutex> lock(view->mutex);
      view->entity = e.index;
      view->histogram = std::move(h);
      view->ready = true;
    });
  }
  selectedIsVolume_ = copy_ && copy_->has<VolumeActor>(onlyEntity(*copy_));
  if (!selectedIsVolume_) volumeLoaded_ = false;
  if (selectedIsVolume_ && !volumeRequested_) requestVolumeView(selected_);
}

void Editor::refreshMembers() {
  members_.clear();
  rules_.clear();
  sources_.clear();
  if (!copy_ || !schema_) return;
  const Entity e = onlyEntity(*copy_);
  if (const SceneSources* src = copy_->tryGet<SceneSources>(e)) sources_ = src->members;
  for (const std::string& key : schema_->keys()) {
    std::optional<ComponentMembers> m = schema_->component(key)->write(*copy_, e);
    if (!m) continue;
    members_[key] = m->json;
    // The parser's own limits for every member: read them back on a scratch copy.
    std::shared_ptr<Registry> probe = copyEntity(*copy_, e, *schema_);
    (void)applyComponentEdit(*probe, onlyEntity(*probe), *schema_, key, m->json, sceneDir_, "inspector", &rules_);
  }
}

bool Editor::editComponent(const std::string& key, const nlohmann::ordered_json& members) {
  if (!takeCopy()) return false;
  std::shared_ptr<Registry> copy = copyEntity(*copy_, onlyEntity(*copy_), *schema_);
  const Entity ce = onlyEntity(*copy);
  const std::optional<ComponentMembers> before = schema_->component(key)->write(*copy_, onlyEntity(*copy_));
  if (Status s = applyComponentEdit(*copy, ce, *schema_, key, members, sceneDir_, "inspector"); !s) {
    report(s);
    refreshMembers();  // the widgets show the values in force
    return false;
  }
  // A camera moved by hand leaves its path (undo brings the path back).
  bool leftPath = false;
  if (key == Transform::kName && copy->has<CameraPath>(ce)) {
    copy->remove<CameraPath>(ce);
    leftPath = true;
  }
  if (armed_) {
    pushUndo(std::move(*armed_));
    armed_.reset();
  } else {
    pushUndo();
  }
  copy_ = copy;
  postCopy(selected_, copy_);
  if (document_) {
    const std::string name = entityName(selected_);
    const std::optional<ComponentMembers> after = schema_->component(key)->write(*copy_, ce);
    if (!after) {
      document_->removeComponent(selected_.index, key);
    } else if (!after->needsSource || !before) {
      // Complete in its members: written whole (a new component: with its source).
      nlohmann::ordered_json json = after->json;
      if (!before)
        for (auto it = members.begin(); it != members.end(); ++it)
          if (!json.contains(it.key())) json[it.key()] = it.value();
      document_->setComponent(selected_.index, key, json, name, false);
    } else {
      // Only the members that changed, merged into what the file says.
      nlohmann::ordered_json changed = nlohmann::ordered_json::object();
      for (auto it = after->json.begin(); it != after->json.end(); ++it)
        if (!before->json.contains(it.key()) || before->json[it.key()] != it.value()) changed[it.key()] = it.value();
      if (key == VolumeActor::kName) changed.erase("transferFunction");  // the transfer-function file carries it
      if (!changed.empty()) document_->setComponent(selected_.index, key, changed, name, true);
    }
    if (leftPath) document_->removeComponent(selected_.index, CameraPath::kName);
  }
  if (leftPath) message_ = "the camera left its path (undo brings it back)";
  followCopy();
  return true;
}

void Editor::addComponent(const std::string& key) {
  if (!takeCopy() || !schema_ || !schema_->component(key)) return;
  if (members_.count(key)) {
    message_ = "the entity already has a " + key;
    return;
  }
  editOnRenderThread(key, schema_->component(key)->example, false);
}

// An edit that loads data (a new component's source, a changed source) runs
// on the render thread, which then sends the new copy back; a problem is a
// message and the undo step is taken back when the copy arrives.
void Editor::editOnRenderThread(const std::string& key, const nlohmann::ordered_json& members, bool merge) {
  pushUndo();
  if (document_) document_->setComponent(selected_.index, key, members, entityName(selected_), merge);
  copy_.reset();
  members_.clear();
  {
    std::lock_guard<std::mutex> lock(inspector_->mutex);
    inspector_->ready = false;
  }
  const uint64_t id = service_.post([view = inspector_, e = selected_, schema = schema_, key, members, dir = sceneDir_](Engine& engine) {
    const Status s = applyComponentEdit(engine.registry(), e, *schema, key, members, dir, key);
    std::shared_ptr<const Registry> copy = copyEntity(engine.registry(), e, *schema);
    std::lock_guard<std::mutex> lock(view->mutex);
    view->entity = e.index;
    view->copy = std::move(copy);
    view->error = s ? "" : s.error().format();
    view->ready = true;
  });
  undoIfFailed_ = true;
  pendingEdits_.push_back(PendingEdit{id, Clock::now()});
  lastChange_ = Clock::now();
  lastChangeWasView_ = false;
}

void Editor::addEntity() {
  if (!schema_) return;
  // A new entity with a transform in front of the camera; its index never
  // reuses a removed one's (indices name entities in the saved scene).
  const vec3 at = frame_.camera.position + 10.0f * (frame_.camera.rotation * vec3(0, 0, -1));
  addedAt_ = at;
  addedEntity_->store(0);
  addedBefore_ = snapshot();
  service_.post([result = addedEntity_, at](Engine& engine) {
    Registry& r = engine.registry();
    const Entity e = r.create(false);
    r.emplace<Name>(e, Name{"entity " + std::to_string(e.index)});
    r.emplace<Transform>(e, Transform{at, quat(1, 0, 0, 0), vec3(1.0f)});
    result->store((uint64_t(e.generation) << 32 | e.index) + 1);
  });
}

// The entity addEntity() asked for, once the render thread made it: the
// undo step (back to an empty entity and the document before) and the
// document's new entity.
void Editor::takeAddedEntity() {
  const uint64_t code = addedEntity_->exchange(0);
  if (code == 0 || !addedBefore_) return;
  Entity e;
  e.index = uint32_t((code - 1) & 0xffffffffu);
  e.generation = uint32_t((code - 1) >> 32);
  Snapshot before = std::move(*addedBefore_);
  addedBefore_.reset();
  before.entity = e.index;
  auto empty = std::make_shared<Registry>();
  (void)empty->create();
  before.copy = empty;
  pushUndo(std::move(before));
  const std::string name = "entity " + std::to_string(e.index);
  if (document_) {
    document_->addEntity(e.index, name);
    document_->setComponent(e.index, Transform::kName,
                            {{"position", {addedAt_.x, addedAt_.y, addedAt_.z}}, {"rotation", {0, 0, 0, 1}}, {"scale", {1, 1, 1}}},
                            name);
  }
  select(e);
  message_ = "added '" + name + "': give it components below";
}

void Editor::removeEntity() {
  if (!takeCopy()) return;
  pushUndo();
  auto empty = std::make_shared<Registry>();
  (void)empty->create();
  postCopy(selected_, empty);
  if (document_) document_->removeEntity(selected_.index);
  message_ = "removed '" + entityName(selected_) + "' (undo brings it back)";
  selected_ = Entity{};
  selectedIsVolume_ = false;
  copy_.reset();
  members_.clear();
}

void Editor::recordKey() {
  pushUndo();
  const CameraPose p = flying_ ? pose() : frame_.camera;
  const double t = keys_.empty() ? 0.0 : keys_.back().time + std::max(0.5, recordClock_ - lastRecord_);
  keys_.push_back(CameraKeyframe{t, p.position, p.rotation, std::nullopt});
  lastRecord_ = recordClock_;
}

Status Editor::savePath(const std::string& file) {
  Result<CameraPathCurve> curve = CameraPathCurve::create(keys_, file);
  if (!curve) return curve.error();
  if (Status s = saveWithBackup(file, cameraPathToJson(*curve)); !s) return s;
  // The recorded path drives the camera from now on (playback, the scene's save).
  auto shared = std::make_shared<const CameraPathCurve>(*curve);
  service_.post([shared](Engine& engine) {
    Registry& r = engine.registry();
    const Entity cam = r.view<Camera, Transform>().front();
    if (!cam.valid()) return;
    if (CameraPath* p = r.tryGet<CameraPath>(cam))
      p->curve = shared;
    else
      r.emplace<CameraPath>(cam, CameraPath{shared});
  });
  if (document_) {
    const std::vector<EntitySummary> entities = service_.entities();
    const auto camera = std::find_if(entities.begin(), entities.end(), [](const EntitySummary& e) {
      return std::find(e.components.begin(), e.components.end(), Camera::kName) != e.components.end();
    });
    if (camera != entities.end()) document_->setCameraPath(camera->entity.index, *curve, camera->name);
  }
  message_ = "saved the camera path (" + std::to_string(keys_.size()) + " keys) to " + file;
  return Ok{};
}

Status Editor::saveTf(const std::string& file) {
  Result<TransferFunction> built = tf_.build();
  if (!built) return built.error();
  if (Status s = saveWithBackup(file, transferFunctionToJson(*built)); !s) return s;
  message_ = "saved the transfer function to " + file;
  return Ok{};
}

Status Editor::loadTf(const std::string& file) {
  Result<TransferFunction> tf = loadTransferFunction(file);
  if (!tf) return tf.error();
  pushUndo();
  tf_ = TfEditModel(*tf, volume_->histogram.lo, volume_->histogram.hi);
  applyTf(false);
  message_ = "loaded " + file;
  return Ok{};
}

Status Editor::saveScene(const std::string& file) {
  if (!document_) return Error("", "", "the scene could not be opened for saving");
  const Status s = document_->save(file.empty() && !document_->hasFile() ? sceneSaveAs_ : file, overwriteChanged_);
  overwriteChanged_ = !s && s.error().format().find("changed on disk") != std::string::npos;
  if (s) message_ = "saved " + document_->file().string();
  return s;
}

// ------------------------------------------------------------------ script

std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> w;
  for (std::string s; in >> s;) {
    if (s[0] == '#') break;
    w.push_back(s);
  }
  return w;
}

// Runs script lines until one must wait for the render thread; false when
// the script is done.
bool Editor::runScript() {
  while (scriptLine_ < script_.size() && !quit_) {
    const std::vector<std::string> w = words(script_[scriptLine_]);
    const std::string where = options_.script + ":" + std::to_string(scriptLine_ + 1) + ": ";
    if (w.empty()) {
      ++scriptLine_;
      continue;
    }
    auto num = [&](size_t i) {
      if (i >= w.size()) throw std::runtime_error("'" + w[0] + "' needs more arguments");
      const double v = std::stod(w[i]);  // throws on garbage and on 1e999
      if (!std::isfinite(v) || std::abs(v) > 1e9) throw std::runtime_error("'" + w[i] + "': expected a finite number within 1e9");
      return v;
    };
    auto jsonFrom = [&](size_t first) {  // the words from `first` on, as one JSON value
      std::string text;
      for (size_t i = first; i < w.size(); ++i) text += (i > first ? " " : "") + w[i];
      nlohmann::ordered_json v = nlohmann::ordered_json::parse(text, nullptr, false);
      if (v.is_discarded()) throw std::runtime_error("'" + text + "' is not JSON");
      return v;
    };
    try {
      const std::string& c = w[0];
      if (c == "wait-final") {  // until the view is rendered final with every edit
        if (!waitStart_) {  // one UI frame first, so that this frame's view reaches the render thread
          waitStart_ = Clock::now();
          return true;
        }
        const bool done = service_.waitIdle(0.0) && frame_.sequence == service_.published() &&
                          frame_.state == RenderState::Final && frame_.commandsApplied >= service_.posted();
        if (!done) {
          if (msSince(*waitStart_) > 300000.0) throw std::runtime_error("no final frame within 300 s");
          return true;
        }
        waitStart_.reset();
      } else if (c == "fly") {  // fly RIGHT UP FORWARD (metres, camera frame)
        startFlying();
        const vec3 f = forwardOf(yaw_, pitch_), r = glm::normalize(glm::cross(f, vec3(0, 1, 0)));
        position_ += float(num(1)) * r + float(num(2)) * vec3(0, 1, 0) + float(num(3)) * f;
      } else if (c == "look") {  // look YAW PITCH (degrees, added)
        startFlying();
        yaw_ += glm::radians(float(num(1)));
        pitch_ = std::clamp(pitch_ + glm::radians(float(num(2))), -1.5f, 1.5f);
      } else if (c == "pick") {  // pick U V (0..1 of the image), then wait for the answer
        if (!waitingPick_) pickAt(float(num(1)), float(num(2)));
        if (!pickResult_->has_value()) return true;
        waitingPick_ = false;
        const PickHit hit = **pickResult_;
        if (!hit.hit) throw std::runtime_error("the pick met nothing");
        for (const EntitySummary& s : service_.entities())
          if (s.entity.index == hit.entity) select(s.entity);
        std::printf("nimbus-editor: picked entity %u (%s)\n", hit.entity, hit.medium ? "medium" : "surface");
      } else if (c == "expect-selected") {  // expect-selected COMPONENT
        if (w.size() < 2) throw std::runtime_error("expect-selected needs a component name");
        bool has = false;
        for (const EntitySummary& s : service_.entities())
          if (s.entity == selected_)
            for (const std::string& k : s.components) has = has || k == w[1];
        if (!has) throw std::runtime_error("the selected entity has no " + w[1]);
      } else if (c == "wait-ms") {  // wait-ms N: UI frames go on for N ms (a drag's pace)
        if (!waitStart_) {
          waitStart_ = Clock::now();
          return true;
        }
        if (msSince(*waitStart_) < num(1)) return true;
        waitStart_.reset();
      } else if (c == "wait-volume") {  // until the selected volume's histogram arrived
        if (!volumeLoaded_) return true;
      } else if (c == "tf-add") {
        tfEdit([&](TfEditModel& model) { return model.addOpacityPoint(num(1), num(2)); });
      } else if (c == "tf-move") {  // tf-move INDEX VALUE ALPHA [drag]: a drag step, or its end
        const bool drag = w.size() > 4 && w[4] == "drag";
        tfEdit([&](TfEditModel& model) { return model.moveOpacityPoint(size_t(num(1)), num(2), num(3)); }, drag);
      } else if (c == "tf-remove") {
        tfEdit([&](TfEditModel& model) { return model.removeOpacityPoint(size_t(num(1))); });
      } else if (c == "tf-color") {
        tfEdit([&](TfEditModel& model) { return model.setColor(size_t(num(1)), vec3(float(num(2)), float(num(3)), float(num(4)))); });
      } else if (c == "tf-range") {
        tfEdit([&](TfEditModel& model) { return model.setRange(num(1), num(2)); });
      } else if (c == "tf-window") {  // tf-window SHIFT SCALE [drag]
        tfEdit([&](TfEditModel& model) { return model.windowLevel(num(1), num(2)); }, w.size() > 3 && w[3] == "drag");
      } else if (c == "tf-save") {
        report(saveTf(w.at(1)));
      } else if (c == "tf-load") {
        report(loadTf(w.at(1)));
      } else if (c == "key") {
        recordKey();
      } else if (c == "advance") {  // advance SECONDS of recording clock
        recordClock_ += num(1);
      } else if (c == "path-save") {
        report(savePath(w.at(1)));
      } else if (c == "scene-save") {
        report(saveScene(w.size() > 1 ? w[1] : ""));
      } else if (c == "set-position") {  // set-position X Y Z: the selected entity's transform
        if (!takeCopy()) return true;  // the render thread's copy is on its way
        if (!members_.count(Transform::kName)) throw std::runtime_error("the selected entity has no transform");
        if (!editComponent(Transform::kName, {{"position", {num(1), num(2), num(3)}}})) throw std::runtime_error(message_);
      } else if (c == "set-step") {  // set-step VOXELS: the selected volume actor's ray step
        if (!takeCopy()) return true;
        if (!members_.count(VolumeActor::kName)) throw std::runtime_error("the selected entity has no volume actor");
        editComponent(VolumeActor::kName, {{"step", num(1)}});  // a bad step is a message (expect-message)
      } else if (c == "set") {  // set COMPONENT MEMBER JSON: any member, as the scene format writes it
        if (!takeCopy()) return true;
        if (w.size() < 4) throw std::runtime_error("set needs COMPONENT MEMBER VALUE");
        const nlohmann::ordered_json v = jsonFrom(3);
        if (!members_.count(w[1])) throw std::runtime_error("the selected entity has no " + w[1]);
        editComponent(w[1], {{w[2], v}});
      } else if (c == "set-source") {  // set-source COMPONENT MEMBER JSON: what it is made from (reloads)
        if (!takeCopy()) return true;
        if (w.size() < 4) throw std::runtime_error("set-source needs COMPONENT MEMBER VALUE");
        const nlohmann::ordered_json v = jsonFrom(3);
        auto src = sources_.find(w[1]);
        if (src == sources_.end()) throw std::runtime_error("the selected entity's " + w[1] + " has no source from a file");
        nlohmann::ordered_json source = src->second;
        source[w[2]] = v;
        editOnRenderThread(w[1], source, true);
      } else if (c == "drill") {  // drill U V [MM]: one burr of the drill at image point (U, V)
        if (!takeCopy()) return true;
        if (w.size() > 3) drillRadiusMm_ = float(std::clamp(num(3), 0.01, 1000.0));
        (void)drillAt(float(num(1)), float(num(2)));  // refused: a message (expect-message)
      } else if (c == "save-voxels") {  // save-voxels [FILE]: the selected editable actor's eroded voxels; waits
        if (!voxelSave_ && !voxelWaiting_) {
          if (!takeCopy()) return true;
          saveVoxels(w.size() > 1 ? w[1] : "");
          voxelWaiting_ = bool(voxelSave_);
        }
        if (voxelSave_) return true;
        voxelWaiting_ = false;
      } else if (c == "add-component") {  // add-component KEY: the component's example
        if (!takeCopy()) return true;
        addComponent(w.at(1));
      } else if (c == "remove-component") {
        if (!takeCopy()) return true;
        if (!members_.count(w.at(1))) throw std::runtime_error("the selected entity has no " + w[1]);
        editComponent(w[1], nullptr);
      } else if (c == "add-entity") {  // then waits until it is made and selected
        if (!addedBefore_ && !waitingAdd_) {
          addEntity();
          waitingAdd_ = true;
        }
        if (addedBefore_) return true;
        waitingAdd_ = false;
      } else if (c == "remove-entity") {
        if (!takeCopy()) return true;
        removeEntity();
      } else if (c == "select") {  // select NAME
        std::string name;
        for (size_t i = 1; i < w.size(); ++i) name += (i > 1 ? " " : "") + w[i];
        bool found = false;
        for (const EntitySummary& x : service_.entities())
          if (x.name == name && !found) {
            select(x.entity);
            found = true;
          }
        if (!found) throw std::runtime_error("no entity named '" + name + "'");
      } else if (c == "undo") {
        undo();
      } else if (c == "redo") {
        redo();
      } else if (c == "frame-save") {  // the last rendered frame (final quality when waited for)
        const Status s = writeRgb8(w.at(1), Rgb8Image{frame_.width, frame_.height, frame_.rgb});
        if (!s) throw std::runtime_error(s.error().format());
      } else if (c == "screenshot") {
        screenshotFile_ = w.at(1);
        ++scriptLine_;
        screenshotNow_ = true;
        return true;
      } else if (c == "expect-message") {  // expect-message TEXT...: the last message contains it
        std::string text;
        for (size_t i = 1; i < w.size(); ++i) text += (i > 1 ? " " : "") + w[i];
        if (message_.find(text) == std::string::npos)
          throw std::runtime_error("expected a message containing '" + text + "', got '" + message_ + "'");
      } else if (c == "quit") {
        quit_ = true;
      } else {
        throw std::runtime_error("unknown command '" + c + "'");
      }
    } catch (const std::exception& e) {
      scriptFailed(where + e.what());
      return false;
    }
    ++scriptLine_;
  }
  return scriptLine_ < script_.size();
}

// ------------------------------------------------------------------ input

void Editor::handleInput(double dt) {
  ImGuiIO& io = ImGui::GetIO();
  moving_ = false;
  if (!io.WantCaptureKeyboard) {
    const bool ctrl = io.KeyCtrl;
    if (ctrl && ImGui::IsKeyPressed(GLFW_KEY_Z, false)) undo();
    if (ctrl && ImGui::IsKeyPressed(GLFW_KEY_Y, false)) redo();
    if (ctrl && ImGui::IsKeyPressed(GLFW_KEY_S, false)) report(saveScene(""));
    if (!ctrl && ImGui::IsKeyPressed(GLFW_KEY_K, false)) recordKey();
    if (!ctrl && ImGui::IsKeyPressed(GLFW_KEY_D, false) && !flying_) drill_ = !drill_;
    if (!ctrl && ImGui::IsKeyPressed(GLFW_KEY_O, false)) orbit_ = !orbit_;
    vec3 move(0.0f);
    auto down = [&](int a, int b) { return glfwGetKey(window_, a) == GLFW_PRESS || glfwGetKey(window_, b) == GLFW_PRESS; };
    if (!ctrl) {
      if (down(GLFW_KEY_W, GLFW_KEY_UP)) move.z += 1.0f;
      if (down(GLFW_KEY_S, GLFW_KEY_DOWN)) move.z -= 1.0f;
      if (down(GLFW_KEY_D, GLFW_KEY_RIGHT)) move.x += 1.0f;
      if (down(GLFW_KEY_A, GLFW_KEY_LEFT)) move.x -= 1.0f;
      if (down(GLFW_KEY_E, GLFW_KEY_PAGE_UP)) move.y += 1.0f;
      if (down(GLFW_KEY_Q, GLFW_KEY_PAGE_DOWN)) move.y -= 1.0f;
    }
    if (move != vec3(0.0f)) {
      startFlying();
      const vec3 f = forwardOf(yaw_, pitch_), r = glm::normalize(glm::cross(f, vec3(0, 1, 0)));
      position_ += float(dt) * speed_ * (move.x * r + move.y * vec3(0, 1, 0) + move.z * f);
      moving_ = true;
    }
  }
}

void Editor::drawViewport(float width, float height) {
  ImGuiIO& io = ImGui::GetIO();
  const ImVec2 origin = ImGui::GetCursorScreenPos();
  ImGui::Image(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(textures_[0])), ImVec2(width, height));
  const bool hovered = ImGui::IsItemHovered();
  const float u = (io.MousePos.x - origin.x) / width, v = (io.MousePos.y - origin.y) / height;
  if (drill_) {
    // The drill (paper 002): left button held, burrs where the ray meets
    // the selected editable actor's material, 30 a second.
    if (hovered && ImGui::IsMouseDown(ImGuiMouseButton_Left) && msSince(lastDrill_) > 1000.0 / 30.0) {
      drillAt(u, v);
      lastDrill_ = Clock::now();
      moving_ = true;
    }
  } else if (hovered && ImGui::IsMouseClicked(ImGuiMouseButton_Left) && !orbit_) {
    pickAt(u, v);
  }
  if (hovered && io.MouseWheel != 0.0f) {
    if (orbit_)
      orbitDistance_ = std::max(0.01f, orbitDistance_ * std::pow(0.9f, io.MouseWheel));
    else
      speed_ = std::clamp(speed_ * std::pow(1.25f, io.MouseWheel), 0.01f, 1.0e5f);
  }
  const bool looking = ImGui::IsMouseDragging(ImGuiMouseButton_Right) || (orbit_ && ImGui::IsMouseDragging(ImGuiMouseButton_Left));
  if (looking) {
    startFlying();
    yaw_ += io.MouseDelta.x * 0.005f;
    pitch_ = std::clamp(pitch_ - io.MouseDelta.y * 0.005f, -1.5f, 1.5f);
    moving_ = true;
  }
  if (orbit_ && flying_) {
    // Around the selected entity's picked point: the camera keeps its
    // distance and looks at it.
    position_ = orbitTarget_ - orbitDistance_ * forwardOf(yaw_, pitch_);
  }
  // State line over the image.
  char state[96];
  if (frame_.state == RenderState::Preview && service_.state() == RenderState::Refining)
    std::snprintf(state, sizeof state, "refining %d %%", int(service_.progress() * 100.0f));
  else
    std::snprintf(state, sizeof state, "%s", renderStateName(frame_.state));
  ImGui::GetWindowDrawList()->AddText(ImVec2(origin.x + 8, origin.y + 6), IM_COL32(255, 255, 255, 230), state);
  if (drill_) {
    char drill[96];
    std::snprintf(drill, sizeof drill, "drill (D): %.1f mm; left button erodes", drillRadiusMm_);
    ImGui::GetWindowDrawList()->AddText(ImVec2(origin.x + 8, origin.y + 38), IM_COL32(255, 200, 120, 230), drill);
  }
  if (flying_) {
    char fly[96];
    std::snprintf(fly, sizeof fly, "%s, speed %.3g m/s", orbit_ ? "orbit" : "fly", speed_);
    ImGui::GetWindowDrawList()->AddText(ImVec2(origin.x + 8, origin.y + 22), IM_COL32(255, 255, 255, 200), fly);
  }
}

void Editor::drawScenePanel() {
  ImGui::TextUnformatted(document_ && document_->hasFile() ? document_->file().string().c_str()
                                                            : ("built-in scene '" + options_.builtinName + "'").c_str());
  if (document_ && document_->dirty()) {
    ImGui::SameLine();
    ImGui::TextColored(ImVec4(1, 0.8f, 0.3f, 1), "(unsaved)");
  }
  if (!document_ || !document_->hasFile()) ImGui::InputText("save as", &sceneSaveAs_);
  if (ImGui::Button("save scene")) report(saveScene(""));
  ImGui::SameLine();
  if (ImGui::Button("undo")) undo();
  ImGui::SameLine();
  if (ImGui::Button("redo")) redo();
  if (ImGui::BeginListBox("entities", ImVec2(-1, 140))) {
    for (const EntitySummary& e : service_.entities()) {
      std::string label = (e.name.empty() ? "entity " + std::to_string(e.entity.index) : e.name) + "  [";
      for (size_t i = 0; i < e.components.size(); ++i) label += (i ? ", " : "") + e.components[i];
      label += "]##" + std::to_string(e.entity.index);
      if (ImGui::Selectable(label.c_str(), e.entity == selected_)) select(e.entity);
    }
    ImGui::EndListBox();
  }
  drawInspector();
  float t = float(time_);
  if (ImGui::SliderFloat("time (s)", &t, 0.0f, 60.0f)) {
    time_ = t;
    flying_ = false;
  }
  ImGui::Checkbox("play", &playing_);
  ImGui::SameLine();
  ImGui::SliderFloat("speed", &playSpeed_, 0.05f, 4.0f);
  ImGui::SliderFloat("resolution scale", &renderScale_, 0.1f, 1.0f);
  if (flying_ && ImGui::Button("back to the camera path")) flying_ = false;
  for (const std::string& warning : options_.warnings)
    ImGui::TextColored(ImVec4(1.0f, 0.75f, 0.2f, 1.0f), "warning: %s", warning.c_str());
}

// One member's widget, by its JSON type and the parser's rule for it;
// true when the user changed `value`.
bool Editor::drawMember(const std::string& key, const std::string& name, const std::string& pointer,
                        nlohmann::ordered_json& value, const std::string& parent) {
  const auto rule = rules_.find(pointer);
  const MemberRule* r = rule == rules_.end() ? nullptr : &rule->second;
  const std::string unit = unitOf(key, name);
  const std::string label = name + (unit.empty() ? "" : " (" + unit + ")") + "##" + pointer;
  bool changed = false;
  auto clampTo = [&](double x) {
    if (!r) return x;
    const double eps = 1e-6 * std::max(1.0, std::abs(x));
    if (x < r->lo || (r->loOpen && x <= r->lo)) x = r->loOpen ? r->lo + eps : r->lo;
    if (x > r->hi || (r->hiOpen && x >= r->hi)) x = r->hiOpen ? r->hi - eps : r->hi;
    return x;
  };
  if (value.is_boolean()) {
    bool b = value.get<bool>();
    if (ImGui::Checkbox(label.c_str(), &b)) value = b, changed = true;
  } else if (value.is_string() && r && r->kind == MemberRule::Kind::Choice) {
    const std::string now = value.get<std::string>();
    if (ImGui::BeginCombo(label.c_str(), now.c_str())) {
      for (const std::string& c : r->choices)
        if (ImGui::Selectable(c.c_str(), c == now)) value = c, changed = true;
      ImGui::EndCombo();
    }
  } else if (value.is_string()) {
    std::string text = value.get<std::string>();
    if (ImGui::InputText(label.c_str(), &text, ImGuiInputTextFlags_EnterReturnsTrue)) value = text, changed = true;
  } else if (value.is_number_integer() || (value.is_number() && r && r->kind == MemberRule::Kind::Integer)) {
    int x = int(std::clamp<int64_t>(value.get<int64_t>(), -2000000000, 2000000000));
    const int lo = r ? int(std::max(-2e9, r->lo)) : 0, hi = r ? int(std::min(2e9, r->hi)) : 0;
    if (ImGui::DragInt(label.c_str(), &x, std::max(0.2f, std::abs(float(x)) * 0.01f), lo, hi))
      value = int64_t(clampTo(x)), changed = true;
  } else if (value.is_number()) {
    double x = value.get<double>();
    const double lo = r && std::isfinite(r->lo) ? r->lo : -1e9, hi = r && std::isfinite(r->hi) ? r->hi : 1e9;
    const float speed = float(std::max(1e-4, std::abs(x) * 0.005));
    if (ImGui::DragScalar(label.c_str(), ImGuiDataType_Double, &x, speed, &lo, &hi, "%.5g"))
      value = clampTo(x), changed = true;
  } else if (value.is_array() && value.size() == 3 && value[0].is_number() && value[1].is_number() && value[2].is_number()) {
    float v[3] = {value[0].get<float>(), value[1].get<float>(), value[2].get<float>()};
    const bool nonNegative = r && r->kind == MemberRule::Kind::NonNegativeVec3;
    const bool edited = isColour(name, parent)
                            ? ImGui::ColorEdit3(label.c_str(), v, ImGuiColorEditFlags_Float | ImGuiColorEditFlags_HDR)
                            : ImGui::DragFloat3(label.c_str(), v, std::max(1e-3f, 0.005f * std::abs(v[0]) + 0.005f * std::abs(v[1])),
                                                nonNegative ? 0.0f : -1e9f, 1e9f, "%.4g");
    if (edited) {
      for (int i = 0; i < 3; ++i) v[i] = nonNegative ? std::max(0.0f, v[i]) : v[i];
      value = {v[0], v[1], v[2]};
      changed = true;
    }
  } else if (value.is_array() && value.size() == 4 && name == "rotation") {
    // A quaternion [x, y, z, w], shown as Euler angles.
    const quat q(value[3].get<float>(), value[0].get<float>(), value[1].get<float>(), value[2].get<float>());
    vec3 euler = glm::degrees(glm::eulerAngles(q));
    if (ImGui::DragFloat3(("rotation (deg, x y z)##" + pointer).c_str(), &euler.x, 0.5f, -360.0f, 360.0f, "%.1f")) {
      const quat n = quat(glm::radians(euler));
      value = {n.x, n.y, n.z, n.w};
      changed = true;
    }
  } else if (value.is_object()) {
    if (ImGui::TreeNode(label.c_str())) {
      for (auto it = value.begin(); it != value.end(); ++it)
        changed |= drawMember(key, it.key(), pointer + "/" + it.key(), it.value(), name);
      ImGui::TreePop();
    }
  } else if (value.is_array() && (value.empty() || value[0].is_object())) {
    // A list of objects (isosurfaces, cutting planes): edit, add, remove.
    if (ImGui::TreeNode((name + " (" + std::to_string(value.size()) + ")##" + pointer).c_str())) {
      for (size_t i = 0; i < value.size(); ++i) {
        ImGui::PushID(int(i));
        for (auto it = value[i].begin(); it != value[i].end(); ++it)
          changed |= drawMember(key, it.key(), pointer + "/" + std::to_string(i) + "/" + it.key(), it.value(), name);
        if (ImGui::SmallButton("remove")) {
          value.erase(value.begin() + std::ptrdiff_t(i));
          changed = true;
          ImGui::PopID();
          break;
        }
        ImGui::Separator();
        ImGui::PopID();
      }
      if (!value.empty() && ImGui::SmallButton(("add another##" + pointer).c_str())) {
        value.push_back(value.back());
        changed = true;
      }
      ImGui::TreePop();
    }
  } else {
    ImGui::TextDisabled("%s: %s", name.c_str(), value.dump().substr(0, 60).c_str());
  }
  if (ImGui::IsItemActivated() && !armed_) armed_ = snapshot();  // a drag is one undo step
  if (r && ImGui::IsItemHovered()) ImGui::SetTooltip("%s: %s", name.c_str(), r->describe().c_str());
  return changed;
}

void Editor::drawInspector() {
  if (!schema_) return;
  if (!selected_.valid()) {
    if (ImGui::Button("add entity")) addEntity();
    return;
  }
  if (!takeCopy()) {
    ImGui::TextDisabled("loading the components ...");
    return;
  }
  ImGui::TextDisabled("components (hover a member for its valid range)");
  std::string editKey;
  nlohmann::ordered_json edit;
  std::string removeKey;
  std::pair<std::string, nlohmann::ordered_json> sourceEdit;
  for (auto& [key, members] : members_) {
    ImGui::PushID(key.c_str());
    const bool open = ImGui::CollapsingHeader(key.c_str(), ImGuiTreeNodeFlags_DefaultOpen);
    ImGui::SameLine(ImGui::GetContentRegionAvail().x - 50);
    if (ImGui::SmallButton("remove")) removeKey = key;
    if (open) {
      for (auto it = members.begin(); it != members.end(); ++it) {
        const std::string& name = it.key();
        if (key == VolumeActor::kName && name == "transferFunction") {
          ImGui::TextDisabled("transferFunction: the transfer-function panel");
          continue;
        }
        if (key == CameraPath::kName && name == "keyframes") {
          ImGui::TextDisabled("keyframes: %zu (the camera-path panel)", it.value().size());
          continue;
        }
        if (drawMember(key, name, "/" + key + "/" + name, it.value(), key)) {
          editKey = key;
          edit = {{name, it.value()}};
        }
      }
      // What it was made from: changing it loads the data again (on the render thread).
      if (auto src = sources_.find(key); src != sources_.end() && !src->second.empty()) {
        ImGui::TextDisabled("source (a change loads it again)");
        nlohmann::ordered_json source = src->second;
        bool changed = false;
        for (auto it = source.begin(); it != source.end(); ++it)
          changed |= drawMember(key, it.key(), "/" + key + "/" + it.key(), it.value(), key);
        if (changed) sourceEdit = {key, source};
      } else if (schema_->component(key)->write(*copy_, onlyEntity(*copy_))->needsSource) {
        ImGui::TextDisabled("source: made in code (the built-in scene)");
      }
    }
    ImGui::PopID();
  }
  if (!sourceEdit.first.empty()) {
    editOnRenderThread(sourceEdit.first, sourceEdit.second, true);
    return;
  }
  if (!editKey.empty()) {
    editComponent(editKey, edit);
    moving_ = true;
  }
  if (!ImGui::IsAnyItemActive()) armed_.reset();
  if (!removeKey.empty()) editComponent(removeKey, nullptr);
  // Adding and removing.
  if (ImGui::BeginCombo("add component", "choose ...")) {
    for (const std::string& key : schema_->keys())
      if (!members_.count(key) && ImGui::Selectable(key.c_str())) addComponent(key);
    ImGui::EndCombo();
  }
  if (ImGui::Button("add entity")) addEntity();
  ImGui::SameLine();
  if (ImGui::Button("remove entity")) removeEntity();
  // A time-varying actor (paper 003): the frame the time slider shows
  // (frameAt reads only the player's fixed settings: no race with the
  // render thread, which steps the player).
  if (copy_->has<VolumeActor>(onlyEntity(*copy_)))
    if (const std::shared_ptr<SeriesPlayer>& series = copy_->get<VolumeActor>(onlyEntity(*copy_)).series)
      ImGui::Text("series: frame %zu of %zu (%.3g a second, %s)", series->frameAt(time_) + 1, series->series()->frames(),
                  series->framesPerSecond(), series->loops() ? "looped" : "held at the last");
  if (copy_->has<VolumeActor>(onlyEntity(*copy_)) && copy_->get<VolumeActor>(onlyEntity(*copy_)).edits) {
    ImGui::Checkbox("drill (D)", &drill_);
    ImGui::SameLine();
    ImGui::SliderFloat("radius (mm)", &drillRadiusMm_, 0.3f, 30.0f, "%.1f");
    ImGui::TextDisabled("%llu burrs drilled", (unsigned long long)drilled_->load());
    if (options_.saveVoxels) {
      ImGui::SameLine();
      if (ImGui::Button(voxelSave_ ? "saving ..." : "save eroded voxels")) saveVoxels("");
      if (ImGui::IsItemHovered())
        ImGui::SetTooltip("writes the voxels beside the scene (.eroded.nrrd); the actor then loads from them");
    }
  }
}

// A cloud's density-to-opacity and light-to-colour (paper 004, Sec. 5.1):
// not a free curve but the paper's ramp, extinction x max(f - f0, 0) /
// (f_max - f0), drawn over the density histogram, with its threshold f0
// dragged on the curve and the colours of shadowed and sunlit cloud.
void Editor::drawCloudPanel() {
  const nlohmann::ordered_json c = members_[Cloud::kName];  // (an edit below rebuilds members_)
  nlohmann::ordered_json edit;
  Histogram h;
  {
    std::lock_guard<std::mutex> lock(cloud_->mutex);
    if (!cloud_->ready || cloud_->entity != selected_.index) {
      ImGui::TextUnformatted("computing the density histogram ...");
      return;
    }
    h = cloud_->histogram;
  }
  ImGui::Checkbox("log histogram##cloud", &logHistogram_);
  const ImVec2 size(ImGui::GetContentRegionAvail().x, 120);
  const ImVec2 p0 = ImGui::GetCursorScreenPos();
  ImGui::InvisibleButton("cloud-canvas", size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  dl->AddRectFilled(p0, ImVec2(p0.x + size.x, p0.y + size.y), IM_COL32(25, 25, 30, 255));
  for (size_t i = 0; i < h.counts.size(); ++i) {
    const float x0 = p0.x + size.x * float(i) / float(h.counts.size()), x1 = p0.x + size.x * float(i + 1) / float(h.counts.size());
    dl->AddRectFilled(ImVec2(x0, p0.y + size.y * (1.0f - h.height(i, logHistogram_))), ImVec2(x1, p0.y + size.y),
                      IM_COL32(90, 90, 100, 255));
  }
  const float f0 = c.value("densityThreshold", 0.05f);
  const ImVec2 knee(p0.x + f0 * size.x, p0.y + size.y), top(p0.x + size.x, p0.y);
  dl->AddLine(ImVec2(p0.x, p0.y + size.y), knee, IM_COL32(255, 255, 255, 255), 2.0f);
  dl->AddLine(knee, top, IM_COL32(255, 255, 255, 255), 2.0f);
  dl->AddCircleFilled(knee, 5.0f, IM_COL32(255, 220, 120, 255));
  if (ImGui::IsItemActivated()) armed_ = snapshot();
  if (ImGui::IsItemActive() && ImGui::IsMouseDragging(ImGuiMouseButton_Left)) {
    const double f = std::clamp(double((ImGui::GetIO().MousePos.x - p0.x) / size.x), 0.0, 0.999);
    edit = {{"densityThreshold", f}};
  }
  ImGui::TextDisabled("density (0 .. max) across; drag the knee: densityThreshold f0 = %.3f", f0);
  // The colour ramp from shadowed to sunlit (light g from 0 to 1).
  const auto& d = c.at("darkColor");
  const auto& b = c.at("brightColor");
  const vec3 dark(d[0].get<float>(), d[1].get<float>(), d[2].get<float>());
  const vec3 bright(b[0].get<float>(), b[1].get<float>(), b[2].get<float>());
  const ImVec2 q = ImGui::GetCursorScreenPos();
  for (int k = 0; k < 64; ++k) {
    const vec3 col = glm::clamp(glm::mix(dark, bright, (k + 0.5f) / 64.0f) * ((k + 0.5f) / 64.0f), vec3(0.0f), vec3(1.0f));
    dl->AddRectFilled(ImVec2(q.x + size.x * k / 64.0f, q.y), ImVec2(q.x + size.x * (k + 1) / 64.0f, q.y + 12),
                      IM_COL32(int(col.x * 255), int(col.y * 255), int(col.z * 255), 255));
  }
  ImGui::Dummy(ImVec2(size.x, 14));
  ImGui::TextDisabled("colour = g x chromaticity, g = light from 0 (shadowed) to 1 (sunlit)");
  for (const char* member : {"extinction", "darkColor", "brightColor", "ambient"}) {
    nlohmann::ordered_json v = c.at(member);
    if (drawMember(Cloud::kName, member, std::string("/cloud/") + member, v, Cloud::kName)) edit = {{member, v}};
  }
  if (!edit.is_null()) {
    editComponent(Cloud::kName, edit);
    moving_ = true;
  }
}

void Editor::drawTfPanel() {
  if (!selectedIsVolume_ && members_.count(Cloud::kName)) {
    drawCloudPanel();
    return;
  }
  if (!selectedIsVolume_) {
    ImGui::TextWrapped("Select a volume actor or a cloud (click it in the view, or in the entity list) to edit its "
                       "transfer function.");
    return;
  }
  if (!volumeLoaded_) {
    ImGui::TextUnformatted("computing the histogram ...");
    return;
  }
  ImGui::Checkbox("log histogram", &logHistogram_);
  ImGui::SameLine();
  ImGui::Checkbox("power scale (fine near 0)", &opacityScale_.power);
  // The canvas: histogram, opacity curve, points.
  const ImVec2 size(ImGui::GetContentRegionAvail().x, 170);
  const ImVec2 p0 = ImGui::GetCursorScreenPos();
  ImGui::InvisibleButton("tf-canvas", size, ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight |
                                                ImGuiButtonFlags_MouseButtonMiddle);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  dl->AddRectFilled(p0, ImVec2(p0.x + size.x, p0.y + size.y), IM_COL32(25, 25, 30, 255));
  const Histogram& h = volume_->histogram;
  const double lo = h.lo, hi = h.hi;
  auto xOf = [&](double value) { return p0.x + float((value - lo) / (hi - lo)) * size.x; };
  auto yOf = [&](double alpha) { return p0.y + size.y - opacityScale_.toScreen(alpha) * size.y; };
  for (size_t i = 0; i < h.counts.size(); ++i) {
    const float x0 = p0.x + size.x * float(i) / float(h.counts.size()), x1 = p0.x + size.x * float(i + 1) / float(h.counts.size());
    dl->AddRectFilled(ImVec2(x0, p0.y + size.y * (1.0f - h.height(i, logHistogram_))), ImVec2(x1, p0.y + size.y),
                      IM_COL32(90, 90, 100, 255));
  }
  const auto& pts = tf_.opacity();
  for (size_t i = 0; i + 1 < pts.size(); ++i)
    dl->AddLine(ImVec2(xOf(pts[i].value), yOf(pts[i].alpha)), ImVec2(xOf(pts[i + 1].value), yOf(pts[i + 1].alpha)),
                IM_COL32(255, 255, 255, 255), 2.0f);
  for (size_t i = 0; i < pts.size(); ++i) {
    dl->AddCircleFilled(ImVec2(xOf(pts[i].value), yOf(pts[i].alpha)), int(i) == dragPoint_ ? 6.0f : 4.5f,
                        IM_COL32(255, 220, 120, 255));
  }
  ImGuiIO& io = ImGui::GetIO();
  const double mv = lo + double((io.MousePos.x - p0.x) / size.x) * (hi - lo);
  const double ma = opacityScale_.fromScreen(1.0f - (io.MousePos.y - p0.y) / size.y);
  if (ImGui::IsItemActivated() && ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
    dragPoint_ = tf_.nearestOpacityPoint(mv, ma, 8.0 / size.x * (hi - lo), 8.0 / size.y, opacityScale_);
    if (dragPoint_ < 0 && tfEdit([&](TfEditModel& model) { return model.addOpacityPoint(mv, ma); }))
      dragPoint_ = tf_.nearestOpacityPoint(mv, ma, 8.0 / size.x * (hi - lo), 8.0 / size.y, opacityScale_);
    else if (dragPoint_ >= 0)
      pushUndo();
  }
  if (ImGui::IsItemActive() && dragPoint_ >= 0 && ImGui::IsMouseDragging(ImGuiMouseButton_Left)) {
    report(tf_.moveOpacityPoint(size_t(dragPoint_), mv, ma));
    applyTf(true);
    moving_ = true;
  }
  if (ImGui::IsItemDeactivated() && dragPoint_ >= 0) {
    applyTf(false);  // the exact table when the drag ends
    dragPoint_ = -1;
  }
  if (ImGui::IsItemHovered() && ImGui::IsMouseClicked(ImGuiMouseButton_Right)) {
    const int i = tf_.nearestOpacityPoint(mv, ma, 8.0 / size.x * (hi - lo), 8.0 / size.y, opacityScale_);
    if (i >= 0) tfEdit([&](TfEditModel& model) { return model.removeOpacityPoint(size_t(i)); });
  }
  // Window/level: middle-drag moves (x) and widens (y) the whole function.
  if (ImGui::IsItemActive() && ImGui::IsMouseDragging(ImGuiMouseButton_Middle)) {
    if (!windowLeveling_) pushUndo();
    windowLeveling_ = true;
    report(tf_.windowLevel(double(io.MouseDelta.x / size.x) * (hi - lo), std::exp(-0.01 * double(io.MouseDelta.y))));
    applyTf(true);
    moving_ = true;
  } else if (windowLeveling_) {
    windowLeveling_ = false;
    applyTf(false);
  }
  ImGui::TextDisabled("click: add or drag a point; right-click: delete; middle-drag: window/level");
  // Colour stops.
  auto& colors = tf_.colors();
  for (size_t i = 0; i < colors.size(); ++i) {
    ImGui::PushID(int(i));
    float rgb[3] = {colors[i].color.x, colors[i].color.y, colors[i].color.z};
    if (ImGui::ColorEdit3("##c", rgb, ImGuiColorEditFlags_NoInputs)) {
      if (ImGui::IsItemActivated()) pushUndo();
      report(tf_.setColor(i, vec3(rgb[0], rgb[1], rgb[2])));
      applyTf(ImGui::IsItemActive());
    }
    ImGui::SameLine();
    ImGui::Text("%.4g", colors[i].value);
    if ((i % 4) != 3 && i + 1 < colors.size()) ImGui::SameLine();
    ImGui::PopID();
  }
  double range[2] = {tf_.pointsLo(), tf_.pointsHi()};
  if (ImGui::InputScalarN("range", ImGuiDataType_Double, range, 2, nullptr, nullptr, "%.4g", ImGuiInputTextFlags_EnterReturnsTrue))
    tfEdit([&](TfEditModel& model) { return model.setRange(range[0], range[1]); });
  // Presets, mapped onto the data's robust range.
  if (ImGui::BeginCombo("preset", "choose ...")) {
    for (const std::string& name : transferFunctionPresetNames()) {
      if (ImGui::Selectable(name.c_str())) {
        Result<TransferFunction> p = transferFunctionPreset(name);
        if (p) {
          pushUndo();
          tf_ = TfEditModel(p->rescaled(0, 1, tf_.dataLo(), tf_.dataHi()), tf_.dataLo(), tf_.dataHi());
          applyTf(false);
        }
      }
      // Thumbnail: colour times opacity along the range.
      ImGui::SameLine(150);
      const ImVec2 q = ImGui::GetCursorScreenPos();
      Result<TransferFunction> p = transferFunctionPreset(name);
      if (p)
        for (int k = 0; k < 48; ++k) {
          const double s = (k + 0.5) / 48.0;
          const vec3 c = glm::clamp(p->color(s) * float(std::sqrt(p->alpha(s))), vec3(0.0f), vec3(1.0f));
          ImGui::GetWindowDrawList()->AddRectFilled(ImVec2(q.x + 2.0f * float(k), q.y), ImVec2(q.x + 2.0f * float(k + 1), q.y + 12),
                                                    IM_COL32(int(c.x * 255), int(c.y * 255), int(c.z * 255), 255));
        }
      ImGui::NewLine();
    }
    ImGui::EndCombo();
  }
  ImGui::InputText("file", &tfFile_);
  if (ImGui::Button("save TF")) report(saveTf(tfFile_));
  ImGui::SameLine();
  if (ImGui::Button("load TF")) report(loadTf(tfFile_));
  // The pre-integration table (s_f across, s_b up).
  {
    std::lock_guard<std::mutex> lock(volume_->mutex);
    if (volume_->tableSize > 0) {
      glBindTexture(GL_TEXTURE_2D, textures_[1]);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, volume_->tableSize, volume_->tableSize, 0, GL_RGB, GL_UNSIGNED_BYTE,
                   volume_->table.data());
      ImGui::Image(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(textures_[1])), ImVec2(128, 128));
      ImGui::SameLine();
      ImGui::TextWrapped("pre-integration table (s_f across, s_b up), %s", volume_->tableExact ? "exact" : "fast (dragging)");
    }
  }
}

void Editor::drawPathPanel() {
  if (ImGui::Button("record key (K)")) recordKey();
  ImGui::SameLine();
  ImGui::Checkbox("continuously", &recordContinuously_);
  ImGui::SameLine();
  ImGui::SetNextItemWidth(80);
  ImGui::DragFloat("keys/s", &recordRate_, 0.1f, 0.1f, 30.0f);
  if (ImGui::BeginTable("keys", 3, ImGuiTableFlags_Borders | ImGuiTableFlags_ScrollY, ImVec2(0, 110))) {
    for (size_t i = 0; i < keys_.size(); ++i) {
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      ImGui::Text("%zu", i);
      ImGui::TableNextColumn();
      ImGui::PushID(int(i));
      float t = float(keys_[i].time);
      if (ImGui::DragFloat("##t", &t, 0.05f, 0.0f, 1e6f, "%.2f s")) {
        if (ImGui::IsItemActivated()) pushUndo();
        keys_[i].time = t;
      }
      ImGui::PopID();
      ImGui::TableNextColumn();
      ImGui::Text("%.1f %.1f %.1f", keys_[i].position.x, keys_[i].position.y, keys_[i].position.z);
    }
    ImGui::EndTable();
  }
  ImGui::InputText("path file", &pathFile_);
  if (ImGui::Button("save path and play it")) {
    const Status s = savePath(pathFile_);
    report(s);
    if (s) {
      flying_ = false;
      time_ = keys_.empty() ? 0.0 : keys_.front().time;
      playing_ = true;
    }
  }
  ImGui::SameLine();
  if (ImGui::Button("clear")) {
    pushUndo();
    keys_.clear();
  }
}

void Editor::drawPerfPanel() {
  auto median = [](std::deque<float> v) {
    if (v.empty()) return 0.0f;
    std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  ImGui::Text("UI %.1f ms (median), missed UI frames %llu of %llu", double(median(uiMs_)),
              (unsigned long long)missedUiFrames_, (unsigned long long)uiFrames_);
  ImGui::Text("render %.1f ms (%s, %dx%d)", frame_.renderMs, renderStateName(frame_.state), frame_.width, frame_.height);
  std::vector<float> r(renderMs_.begin(), renderMs_.end());
  if (!r.empty()) ImGui::PlotLines("render ms", r.data(), int(r.size()), 0, nullptr, 0.0f, FLT_MAX, ImVec2(0, 50));
  if (ImGui::BeginTable("passes", 2, ImGuiTableFlags_RowBg | ImGuiTableFlags_Borders)) {
    for (const ProfileEntry& e : frame_.entries) {
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      ImGui::TextUnformatted(e.name.c_str());
      ImGui::TableNextColumn();
      if (e.ran)
        ImGui::Text("%8.2f ms%s", e.milliseconds, e.cpuTime ? " cpu" : "");
      else
        ImGui::TextUnformatted("not run");
    }
    ImGui::EndTable();
  }
}

bool Editor::frame() {
  const auto uiStart = Clock::now();
  const double dt = std::min(0.1, std::chrono::duration<double>(uiStart - lastUiFrame_).count());
  lastUiFrame_ = uiStart;
  glfwPollEvents();
  if (glfwWindowShouldClose(window_)) {
    if (document_ && document_->dirty() && !scripted_) {
      glfwSetWindowShouldClose(window_, GLFW_FALSE);
      askQuit_ = true;
    } else {
      return false;
    }
  }

  // What the render thread finished (never waits: a copy under its lock).
  double serviceMs = 0.0;
  {
    const auto t0 = Clock::now();
    if (service_.takeFrame(frame_)) {
      glBindTexture(GL_TEXTURE_2D, textures_[0]);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, frame_.width, frame_.height, 0, GL_RGB, GL_UNSIGNED_BYTE, frame_.rgb.data());
      renderMs_.push_back(float(frame_.renderMs));
      if (frame_.state == RenderState::Final && lastChangeWasView_) refineMs_.push_back(msSince(lastChange_));
      if (renderMs_.size() > 240) renderMs_.pop_front();
      if (!frame_.error.empty()) message_ = frame_.error;
      for (auto it = pendingEdits_.begin(); it != pendingEdits_.end();) {
        if (frame_.commandsApplied >= it->id && !it->previewSeen) {
          it->previewSeen = true;
          previewLatencyMs_.push_back(msSince(it->posted));
        }
        if (frame_.commandsApplied >= it->id && frame_.state == RenderState::Final) {
          finalLatencyMs_.push_back(msSince(it->posted));
          it = pendingEdits_.erase(it);
        } else {
          ++it;
        }
      }
    }
    serviceMs += msSince(t0);
  }
  takeAddedEntity();
  takeSavedVoxels();
  if (pickResult_->has_value() && waitingPick_ && !scripted_) {
    const PickHit hit = **pickResult_;
    waitingPick_ = false;
    if (hit.hit) {
      for (const EntitySummary& s : service_.entities())
        if (s.entity.index == hit.entity) select(s.entity);
      const vec3 dir = frame_.camera.rotation * vec3(0, 0, -1);
      orbitTarget_ = frame_.camera.position + hit.t * dir;
      orbitDistance_ = std::max(0.01f, hit.t);
    } else {
      selected_ = Entity{};
      selectedIsVolume_ = false;
    }
  }
  if (selectedIsVolume_ && !volumeLoaded_) {
    std::lock_guard<std::mutex> lock(volume_->mutex);
    if (volume_->ready && volume_->entity == selected_.index) {
      tf_ = TfEditModel(volume_->tf, volume_->histogram.lo, volume_->histogram.hi);
      volumeLoaded_ = true;
    }
  }

  ImGui_ImplOpenGL3_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  ImGui::NewFrame();
  handleInput(dt);
  if (scripted_ && !quit_ && !screenshotNow_) runScript();
  if (scripted_ && scriptLine_ >= script_.size() && !screenshotNow_) quit_ = true;
  if (playing_ && !flying_) time_ += dt * double(playSpeed_);
  recordClock_ += dt;
  if (recordContinuously_ && recordClock_ - lastRecord_ >= 1.0 / double(recordRate_)) recordKey();

  int fbw = 0, fbh = 0;
  glfwGetFramebufferSize(window_, &fbw, &fbh);
  const float panelWidth = std::min(430.0f, float(fbw) * 0.45f);
  const float viewW = std::max(16.0f, float(fbw) - panelWidth), viewH = float(fbh);
  viewWidth_ = std::max(8, int(viewW * renderScale_));
  viewHeight_ = std::max(8, int(viewH * renderScale_));

  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(viewW, viewH));
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, ImVec2(0, 0));
  ImGui::Begin("viewport", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoBringToFrontOnFocus |
                                        ImGuiWindowFlags_NoScrollWithMouse);
  drawViewport(viewW, viewH);
  ImGui::End();
  ImGui::PopStyleVar();

  ImGui::SetNextWindowPos(ImVec2(viewW, 0));
  ImGui::SetNextWindowSize(ImVec2(panelWidth, float(fbh)));
  ImGui::Begin("nimbus", nullptr, ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse);
  if (!message_.empty()) ImGui::TextColored(ImVec4(1.0f, 0.7f, 0.4f, 1.0f), "%s", message_.c_str());
  if (ImGui::CollapsingHeader("scene", ImGuiTreeNodeFlags_DefaultOpen)) drawScenePanel();
  if (ImGui::CollapsingHeader("transfer function", ImGuiTreeNodeFlags_DefaultOpen)) drawTfPanel();
  if (ImGui::CollapsingHeader("camera path", ImGuiTreeNodeFlags_DefaultOpen)) drawPathPanel();
  if (ImGui::CollapsingHeader("performance", ImGuiTreeNodeFlags_DefaultOpen)) drawPerfPanel();
  ImGui::End();

  if (askQuit_) {
    ImGui::OpenPopup("unsaved changes");
    askQuit_ = false;
  }
  if (ImGui::BeginPopupModal("unsaved changes", nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    ImGui::TextUnformatted("The scene has unsaved changes.");
    if (ImGui::Button("save and quit")) {
      const Status s = saveScene("");
      report(s);
      if (s) quit_ = true;
      ImGui::CloseCurrentPopup();
    }
    ImGui::SameLine();
    if (ImGui::Button("quit without saving")) quit_ = true;
    ImGui::SameLine();
    if (ImGui::Button("cancel")) ImGui::CloseCurrentPopup();
    ImGui::EndPopup();
  }
  ImGui::Render();

  // The view the render thread is to show next.
  {
    const auto t0 = Clock::now();
    ViewRequest view;
    view.width = viewWidth_;
    view.height = viewHeight_;
    view.time = time_;
    view.flying = flying_;
    if (flying_) view.pose = pose();
    view.moving = moving_ || (playing_ && !flying_);
    if (!(view == lastView_)) {
      lastChange_ = Clock::now();
      lastChangeWasView_ = true;
    }
    lastView_ = view;
    service_.setView(view);
    serviceMs += msSince(t0);
  }

  glViewport(0, 0, fbw, fbh);
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  ++uiFrames_;
  const bool lastFrame = (options_.frames > 0 && uiFrames_ >= uint64_t(options_.frames)) || quit_;
  std::string shot = screenshotNow_ ? screenshotFile_ : (lastFrame ? options_.screenshot : "");
  if (!shot.empty()) {
    Rgb8Image img{fbw, fbh, std::vector<uint8_t>(size_t(fbw) * size_t(fbh) * 3)};
    std::vector<uint8_t> flipped(img.pixels.size());
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadBuffer(GL_BACK);
    glReadPixels(0, 0, fbw, fbh, GL_RGB, GL_UNSIGNED_BYTE, flipped.data());
    for (int y = 0; y < fbh; ++y)  // OpenGL rows go bottom-up
      std::copy_n(&flipped[size_t(fbh - 1 - y) * size_t(fbw) * 3], size_t(fbw) * 3, &img.pixels[size_t(y) * size_t(fbw) * 3]);
    const Status s = writeRgb8(shot, img);
    if (!s) {
      std::fprintf(stderr, "nimbus-editor: %s\n", s.error().format().c_str());
      exitCode_ = 1;
    }
    screenshotNow_ = false;
  }
  glfwSwapBuffers(window_);
  // A UI frame is missed when the calls into the render service (taking
  // the frame, posting the view) took longer than a 60 Hz frame: the UI
  // would have waited on the renderer.
  if (serviceMs > 1000.0 / 60.0) ++missedUiFrames_;
  uiMs_.push_back(float(msSince(uiStart)));
  if (service_.state() != RenderState::Final) uiMsWhileRendering_.push_back(msSince(uiStart));
  if (uiMs_.size() > 240) uiMs_.pop_front();
  return !lastFrame;
}

void Editor::writeStats() const {
  if (options_.statsFile.empty()) return;
  auto list = [](const std::vector<double>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
    return s + "]";
  };
  std::string uiMs = "[";
  for (size_t i = 0; i < uiMs_.size(); ++i) uiMs += (i ? ", " : "") + std::to_string(uiMs_[i]);
  uiMs += "]";
  const std::string json = "{\n  \"uiFrames\": " + std::to_string(uiFrames_) + ",\n  \"missedUiFrames\": " +
                           std::to_string(missedUiFrames_) + ",\n  \"recentUiFrameMs\": " + uiMs +
                           ",\n  \"editToPreviewMs\": " + list(previewLatencyMs_) + ",\n  \"editToFinalMs\": " +
                           list(finalLatencyMs_) + ",\n  \"refineAfterViewChangeMs\": " + list(refineMs_) +
                           ",\n  \"uiFrameMsWhileRendering\": " + list(uiMsWhileRendering_) +
                           ",\n  \"refinementsCancelled\": " + std::to_string(service_.refinementsCancelled()) + "\n}\n";
  const Status s = writeTextAtomically(options_.statsFile, json);
  if (!s) std::fprintf(stderr, "nimbus-editor: %s\n", s.error().format().c_str());
}

}  // namespace

int runViewer(std::unique_ptr<Engine> engine, const ViewerOptions& options) {
  glfwSetErrorCallback(errorCallback);
  if (!glfwInit()) {
    std::fprintf(stderr, "nimbus-editor: cannot initialise GLFW (no display? try xvfb-run)\n");
    return 1;
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  GLFWwindow* window = glfwCreateWindow(options.windowWidth, options.windowHeight, options.title.c_str(), nullptr, nullptr);
  if (!window) {
    std::fprintf(stderr, "nimbus-editor: cannot create an OpenGL 3.3 window\n");
    glfwTerminate();
    return 1;
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(0);
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini beside the user's files
  ImGui_ImplGlfw_InitForOpenGL(window, true);
  ImGui_ImplOpenGL3_Init("#version 330");
  int code = 0;
  {
    Editor editor(window, std::move(engine), options);
    while (editor.frame()) {
    }
    editor.writeStats();
    code = editor.exitCode();
  }
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(window);
  glfwTerminate();
  return code;
}

}  // namespace nimbus
