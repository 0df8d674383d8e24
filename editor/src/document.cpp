#include "nimbus/editor/document.h"

#include <cctype>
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

SceneDocument SceneDocument::builtin(const std::string& name) {
  SceneDocument d;
  d.json_ = {{"format", "nimbus-scene"}, {"version", 1}, {"base", "builtin:" + name}, {"edits", nlohmann::ordered_json::array()}};
  return d;
}

void SceneDocument::setTransferFunction(uint32_t index, const TransferFunction& tf, const std::string& name) {
  tfs_.insert_or_assign(index, tf);
  if (!name.empty()) names_[index] = name;
  dirty_ = true;
}

void SceneDocument::setCameraPath(uint32_t index, const CameraPathCurve& path, const std::string& name) {
  paths_.insert_or_assign(index, path);
  if (!name.empty()) names_[index] = name;
  dirty_ = true;
}

void SceneDocument::setComponent(uint32_t index, const std::string& key, nlohmann::ordered_json value,
                                 const std::string& name, bool merge) {
  ComponentEdit& edit = components_[{index, key}];
  if (merge && edit.merge && edit.value.is_object())
    edit.value.update(value);
  else
    edit = ComponentEdit{std::move(value), merge};
  if (!name.empty()) names_[index] = name;
  dirty_ = true;
}

std::string SceneDocument::entityName(uint32_t index) const {
  if (auto it = names_.find(index); it != names_.end()) return it->second;
  if (!based() && json_.contains("entities") && index < json_["entities"].size()) {
    const auto& e = json_["entities"][index];
    if (e.contains("name") && e["name"].is_string()) return e["name"].get<std::string>();
  }
  return "entity" + std::to_string(index);
}

std::string SceneDocument::sideFile(const fs::path& target, const std::string& suffix) const {
  return target.stem().string() + "." + suffix;
}

Result<std::string> SceneDocument::sceneText(const fs::path& target) const {
  if (json_.is_null()) return Error("", "", "nothing to save");
  nlohmann::ordered_json out = json_;
  // A file name fit for a file: the entity's name without separators.
  auto fileName = [&](uint32_t i, const std::string& suffix) {
    std::string n = entityName(i);
    for (char& c : n)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '-';
    return sideFile(target, n + "." + suffix);
  };
  if (based()) {
    // Edits of the base scene: this save's replace earlier ones of the same component.
    nlohmann::ordered_json& edits = out["edits"];
    if (!edits.is_array()) edits = nlohmann::ordered_json::array();
    auto editOf = [&](uint32_t i, const std::string& key, nlohmann::ordered_json value) {
      for (auto it = edits.begin(); it != edits.end();) {
        if (it->value("entity", -1) == int64_t(i) && it->contains(key)) {
          it->erase(key);
          if (it->size() <= 2) {  // only entity and name left
            it = edits.erase(it);
            continue;
          }
        }
        ++it;
      }
      edits.push_back({{"entity", i}, {"name", entityName(i)}, {key, std::move(value)}});
    };
    // One edit object per (entity, component): a volume actor's transfer
    // function and knobs go together.
    std::map<std::pair<uint32_t, std::string>, nlohmann::ordered_json> objects;
    for (const auto& [i, tf] : tfs_) objects[{i, "volumeActor"}]["transferFunction"] = {{"file", fileName(i, "tf.json")}};
    for (const auto& [i, path] : paths_) objects[{i, "cameraPath"}] = {{"file", sideFile(target, "path.json")}};
    for (const auto& [at, edit] : components_) {
      nlohmann::ordered_json& o = objects[at];
      if (edit.merge && o.is_object())
        o.update(edit.value);
      else
        o = edit.value;
    }
    for (const auto& [at, value] : objects) editOf(at.first, at.second, value);
    return out.dump(2) + "\n";
  }
  nlohmann::ordered_json& entities = out["entities"];
  if (!entities.is_array()) return Error(file_.string(), "/entities", "expected an array");
  for (const auto& [i, tf] : tfs_) {
    if (i >= entities.size() || !entities[i].contains("volumeActor"))
      return Error(file_.string(), "/entities/" + std::to_string(i), "no volume actor to give the transfer function");
    entities[i]["volumeActor"]["transferFunction"] = {{"file", fileName(i, "tf.json")}};
  }
  for (const auto& [at, edit] : components_) {
    if (at.first >= entities.size()) return Error(file_.string(), "/entities/" + std::to_string(at.first), "no such entity");
    nlohmann::ordered_json& member = entities[at.first][at.second];
    if (edit.merge && member.is_object())
      member.update(edit.value);
    else
      member = edit.value;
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
  if (target.empty()) return Error("", "", "a built-in scene has no file yet: save it under a name (scene-save FILE, or the file box)");
  Result<std::string> text = sceneText(target);
  if (!text) return text.error();
  std::error_code ec;
  if (target == file_ && stamp_ && !overwriteChanged) {
    const auto now = fs::last_write_time(file_, ec);
    if (!ec && now != *stamp_)
      return Error(target.string(), "", "changed on disk since it was opened; not overwritten (save under another name, or save again to overwrite)");
  }
  const fs::path folder = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  if (!file_.empty() && !based() &&
      fs::weakly_canonical(folder, ec) != fs::weakly_canonical(file_.parent_path().empty() ? fs::path(".") : file_.parent_path(), ec))
    return Error(target.string(), "", "save beside " + file_.filename().string() + ": the files it names are relative to its folder");
  for (const auto& [i, tf] : tfs_) {
    std::string n = entityName(i);
    for (char& c : n)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '-';
    if (Status s = saveWithBackup(folder / sideFile(target, n + ".tf.json"), transferFunctionToJson(tf)); !s) return s;
  }
  for (const auto& [i, path] : paths_)
    if (Status s = saveWithBackup(folder / sideFile(target, "path.json"), cameraPathToJson(path)); !s) return s;
  if (Status s = saveWithBackup(target, *text); !s) return s;
  file_ = target;
  if (based()) json_ = nlohmann::ordered_json::parse(*text);  // later saves keep these edits
  stamp_ = fs::last_write_time(target, ec);
  if (ec) stamp_.reset();
  dirty_ = false;
  return Ok{};
}

}  // namespace nimbus
