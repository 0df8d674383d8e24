#include "nimbus/editor/document.h"

#include <cctype>
#include <limits>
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

void SceneDocument::addEntity(uint32_t index, const std::string& name) {
  added_[index] = name;
  removed_.erase(index);
  names_[index] = name;
  dirty_ = true;
}

void SceneDocument::removeEntity(uint32_t index) {
  removed_.insert(index);
  dirty_ = true;
}

size_t SceneDocument::firstInArray() const {
  if (!based()) return 0;
  if (!loadedEntities_) return std::numeric_limits<size_t>::max();
  const size_t inFile = json_.contains("entities") && json_["entities"].is_array() ? json_["entities"].size() : 0;
  return *loadedEntities_ >= inFile ? *loadedEntities_ - inFile : 0;
}

std::string SceneDocument::entityName(uint32_t index) const {
  if (auto it = names_.find(index); it != names_.end()) return it->second;
  const size_t first = firstInArray();
  if (json_.contains("entities") && index >= first && index - first < json_["entities"].size()) {
    const auto& e = json_["entities"][index - first];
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
  // What each entity gets, per component (null: removed): a volume actor's
  // transfer function and knobs go together.
  std::map<std::pair<uint32_t, std::string>, nlohmann::ordered_json> objects;
  std::set<std::pair<uint32_t, std::string>> merged;
  for (const auto& [i, tf] : tfs_) {
    objects[{i, "volumeActor"}]["transferFunction"] = {{"file", fileName(i, "tf.json")}};
    merged.insert({i, "volumeActor"});
  }
  for (const auto& [i, path] : paths_) {
    objects[{i, "cameraPath"}] = {{"file", sideFile(target, "path.json")}};
    merged.insert({i, "cameraPath"});
  }
  for (const auto& [at, edit] : components_) {
    nlohmann::ordered_json& o = objects[at];
    if (edit.merge && o.is_object() && edit.value.is_object()) {
      o.update(edit.value);
    } else {
      o = edit.value;
      if (!edit.merge) merged.erase(at);
    }
    if (edit.merge) merged.insert(at);
  }

  if (!out.contains("entities") && (!based() || !added_.empty())) out["entities"] = nlohmann::ordered_json::array();
  if (out.contains("entities") && !out["entities"].is_array()) return Error(file_.string(), "/entities", "expected an array");
  const size_t first = firstInArray();
  for (const auto& [i, name] : added_) {
    nlohmann::ordered_json& entities = out["entities"];
    if (i < first) return Error("", "", "entity " + std::to_string(i) + " cannot be added before the loaded ones");
    while (entities.size() <= i - first) entities.push_back(nlohmann::ordered_json::object());
    entities[i - first]["name"] = name;
  }
  nlohmann::ordered_json edits = based() && out.contains("edits") && out["edits"].is_array() ? out["edits"]
                                                                                                : nlohmann::ordered_json::array();
  for (const auto& [at, value] : objects) {
    const auto [i, key] = at;
    if (i >= first) {  // an entity of the file's array
      nlohmann::ordered_json& entities = out["entities"];
      if (i - first >= entities.size()) return Error(file_.string(), "/entities/" + std::to_string(i - first), "no such entity");
      nlohmann::ordered_json& entity = entities[i - first];
      if (value.is_null())
        entity.erase(key);
      else if (merged.count(at) && entity.contains(key) && entity[key].is_object())
        entity[key].update(value);
      else
        entity[key] = value;
      if (key == "cameraPath" && paths_.count(i) && entity[key].is_object()) entity[key].erase("keyframes");
      continue;
    }
    // An edit of the base scene: this save's replaces earlier ones of the same component.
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
    edits.push_back({{"entity", i}, {"name", entityName(i)}, {key, value}});
  }
  // Removed entities: an edit for the base's, gone from the array for the rest.
  for (auto it = removed_.rbegin(); it != removed_.rend(); ++it) {
    if (*it >= first) {
      nlohmann::ordered_json& entities = out["entities"];
      if (*it - first < entities.size()) entities.erase(entities.begin() + std::ptrdiff_t(*it - first));
    } else {
      edits.push_back({{"entity", *it}, {"name", entityName(*it)}, {"remove", true}});
    }
  }
  if (based()) out["edits"] = edits;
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
  // (json_ stays as opened: every save writes it with all the edits made since.)
  stamp_ = fs::last_write_time(target, ec);
  if (ec) stamp_.reset();
  dirty_ = false;
  return Ok{};
}

}  // namespace nimbus
