// What the editor saves. For a scene opened from a file: that file's JSON,
// kept as loaded, with the edits made since applied to it (a transfer
// function becomes a file beside the scene, referenced from the volume
// actor; a recorded camera path a path file referenced from the camera),
// so everything the user wrote by hand survives a save. A built-in scene
// saves as a scene with a base (scene_file.h): "base": "builtin:<name>"
// and the edits, so its procedural content stays procedural.
//
// Saving is safe: every file is written whole or not at all (a temporary
// file, then rename), the version it replaces is kept as <file>.bak, and a
// scene file that changed on disk since it was opened or last saved is not
// overwritten unless asked (the message says so).
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "nimbus/engine/camera_path.h"
#include "nimbus/engine/result.h"
#include "nimbus/media/transfer_function.h"

namespace nimbus {

// Writes `text` atomically, keeping the file it replaces as <file>.bak.
Status saveWithBackup(const std::filesystem::path& file, const std::string& text);

class SceneDocument {
 public:
  SceneDocument() = default;  // nothing to save
  static Result<SceneDocument> open(const std::filesystem::path& file);
  // A built-in scene ("default", "volume-head", ...): saved with a base.
  static SceneDocument builtin(const std::string& name);

  bool hasFile() const { return !file_.empty(); }
  const std::filesystem::path& file() const { return file_; }
  bool dirty() const { return dirty_; }

  // Edits of entity `index` (its position in the file's "entities").
  void setTransferFunction(uint32_t index, const TransferFunction& tf, const std::string& name = "");
  void setCameraPath(uint32_t index, const CameraPathCurve& path, const std::string& name = "");
  // A component as the scene format writes it (the inspector's edits):
  // replaces the entity's member `key` (transform, camera, sun), or with
  // `merge` sets only the members given (a volume actor's knobs).
  // A null `value` removes the component.
  void setComponent(uint32_t index, const std::string& key, nlohmann::ordered_json value, const std::string& name = "",
                    bool merge = false);
  void removeComponent(uint32_t index, const std::string& key) { setComponent(index, key, nullptr); }
  // Entities the editor added (after the loaded ones; their components come
  // by setComponent) and removed (by their index).
  void addEntity(uint32_t index, const std::string& name);
  void removeEntity(uint32_t index);
  // How many entities the loaded scene had (for a scene with a base: the
  // base's and those the file added; one past the largest index), so that
  // indices can be mapped; needed before entities are added to such a scene.
  void setLoadedEntityCount(size_t count) { loadedEntities_ = count; }

  // The scene JSON with the edits applied (files named as save() names them).
  Result<std::string> sceneText(const std::filesystem::path& target) const;
  // Writes the scene to `target` (default: the file it came from) and the
  // transfer-function and path files beside it (<scene>.<entity>.tf.json,
  // <scene>.path.json).
  Status save(std::filesystem::path target = {}, bool overwriteChanged = false);

 private:
  std::string sideFile(const std::filesystem::path& target, const std::string& suffix) const;
  std::filesystem::path file_;
  nlohmann::ordered_json json_;  // in the file's key order
  std::optional<std::filesystem::file_time_type> stamp_;  // of file_ when opened or last saved
  std::map<uint32_t, TransferFunction> tfs_;
  std::map<uint32_t, CameraPathCurve> paths_;
  std::map<uint32_t, std::string> names_;  // entity names given with the edits
  struct ComponentEdit {
    nlohmann::ordered_json value;
    bool merge = false;
  };
  std::map<std::pair<uint32_t, std::string>, ComponentEdit> components_;
  std::map<uint32_t, std::string> added_;  // index -> name
  std::set<uint32_t> removed_;
  std::optional<size_t> loadedEntities_;  // unknown: every index is the base's
  bool based() const { return json_.contains("base"); }
  // Index of the first entity that is in the file's "entities" array (the
  // base's come before it).
  size_t firstInArray() const;
  std::string entityName(uint32_t index) const;
  bool dirty_ = false;
};

}  // namespace nimbus
