#include "nimbus/editor/document.h"

#include <system_error>

#include "nimbus/engine/atomic_file.h"
#include "nimbus/engine/json_reader.h"

namespace nimbus {

namespace fs = std::filesystem;

Status saveWithBackup(const fs::path& file, const std::string& text) {
  std::error_code ec;
  if (fs::exists(file, ec)) {
    fs::path backup = file;
    backup += ".bak";
    fs::copy_file(file, backup, fs::copy_options::overwrite_existing, ec);
    if (ec) return Error(file.string(), "", "cannot keep a backup as " + backup.string() + ": " + ec.message() + "; nothing was written");
  }
  return writeTextAtomically(file, text);
}

Result<SceneDocument> SceneDocument::open(const fs::path& file) {
  Result<std::string> text = readTextFile(file);
  if (!text) return text.error();
  SceneDocument d;
  d.json_ = nlohmann::ordered_json::parse(*text, nullptr, false);
  if (d.json_.is_discarded() || !d.json_.is_object()) return Error(file.string(), "", "not a JSON object");
  d.file_ = file;
  std::error_code ec;
  d.stamp_ = fs::last_write_time(file, ec);
  if (ec) d.stamp_.reset();
  return d;
}

void SceneDocument::setTransferFunction(uint32_t index, const TransferFunction& tf) {
  tfs_.insert_or_assign(index, tf);
  dirty_ = true;
}

void SceneDocument::setCameraPath(uint32_t index, const CameraPathCurve& path) {
  paths_.insert_or_assign(index, path);
  dirty_ = true;
}

std::string SceneDocument::sideFile(const fs::path& target, const std::string& suffix) const {
  return target.stem().string() + "." + suffix;
}

Result<std::string> SceneDocument::sceneText(const fs::path& target) const {
  if (!hasFile()) return Error("", "", "a built-in scene has no scene file to save yet (the scene writer is open work); save its transfer functions and camera paths");
  nlohmann::ordered_json out = json_;
  nlohmann::ordered_json& entities = out["entities"];
  if (!entities.is_array()) return Error(file_.string(), "/entities", "expected an array");
  auto entityName = [&](uint32_t i) {
    const nlohmann::ordered_json& e = entities[i];
    return e.contains("name") && e["name"].is_string() ? e["name"].get<std::string>() : "entity" + std::to_string(i);
  };
  for (const auto& [i, tf] : tfs_) {
    if (i >= entities.size() || !entities[i].contains("volumeActor"))
      return Error(file_.string(), "/entities/" + std::to_string(i), "no volume actor to give the transfer function");
    entities[i]["volumeActor"]["transferFunction"] = {{"file", sideFile(target, entityName(i) + ".tf.json")}};
  }
  for (const auto& [i, path] : paths_) {
    if (i >= entities.size()) return Error(file_.string(), "/entities/" + std::to_string(i), "no such entity for the camera path");
    nlohmann::ordered_json cp = entities[i].contains("cameraPath") ? entities[i]["cameraPath"] : nlohmann::ordered_json::object();
    cp.erase("keyframes");
    cp["file"] = sideFile(target, "path.json");
    entities[i]["cameraPath"] = cp;
  }
  return out.dump(2) + "\n";
}

Status SceneDocument::save(fs::path target, bool overwriteChanged) {
  if (target.empty()) target = file_;
  Result<std::string> text = sceneText(target);
  if (!text) return text.error();
  std::error_code ec;
  if (target == file_ && stamp_ && !overwriteChanged) {
    const auto now = fs::last_write_time(file_, ec);
    if (!ec && now != *stamp_)
      return Error(target.string(), "", "changed on disk since it was opened; not overwritten (save under another name, or save again to overwrite)");
  }
  const fs::path folder = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  if (fs::weakly_canonical(folder, ec) != fs::weakly_canonical(file_.parent_path().empty() ? fs::path(".") : file_.parent_path(), ec))
    return Error(target.string(), "", "save beside " + file_.filename().string() + ": the files it names are relative to its folder");
  for (const auto& [i, tf] : tfs_) {
    const nlohmann::ordered_json& e = json_["entities"][i];
    const std::string name = e.contains("name") && e["name"].is_string() ? e["name"].get<std::string>() : "entity" + std::to_string(i);
    if (Status s = saveWithBackup(folder / sideFile(target, name + ".tf.json"), transferFunctionToJson(tf)); !s) return s;
  }
  for (const auto& [i, path] : paths_)
    if (Status s = saveWithBackup(folder / sideFile(target, "path.json"), cameraPathToJson(path)); !s) return s;
  if (Status s = saveWithBackup(target, *text); !s) return s;
  file_ = target;
  stamp_ = fs::last_write_time(target, ec);
  if (ec) stamp_.reset();
  dirty_ = false;
  return Ok{};
}

}  // namespace nimbus
