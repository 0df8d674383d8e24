// Scene files (JSON; schema in docs/scene-format.md).
//
// A scene is a list of entities, each an object whose keys name components:
//   {"format": "nimbus-scene", "version": 1,
//    "entities": [{"name": "camera", "transform": {...}, "camera": {...}}, ...]}
// Each component key is parsed by a parser registered in a SceneSchema; the
// engine registers its own (registerEngineComponents), and subsystems such as
// terrain and volumes register theirs, so the engine never needs to know them.
// File references are resolved relative to the scene file's folder.
//
// A scene may instead start from a built-in one and change some of its
// entities (what the editor saves for a built-in scene, whose content is
// procedural):
//   {"format": "nimbus-scene", "version": 1, "base": "builtin:default",
//    "edits": [{"entity": 12, "name": "mri head",
//               "volumeActor": {"transferFunction": {"file": "head.tf.json"}}}, ...]}
// `entity` is the entity's index in the built-in scene (its creation
// order, fixed by the code) and `name`, when given, must be its name. Each
// component key replaces that component, parsed as usual, except where the
// component registers an edit parser, which changes only the members it
// is given (a volume actor's transfer function).
//
// Loading is all-or-nothing: every problem found is reported (file, JSON
// pointer, message) and no registry is returned unless there were none.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/json_reader.h"
#include "nimbus/engine/mesh.h"
#include "nimbus/engine/result.h"

namespace nimbus {

// Assets shared by the entities of one scene load (a glTF used twice is
// loaded once).
struct SceneAssets {
  std::map<std::string, std::shared_ptr<const MeshAsset>> meshes;  // by canonical path
  // Subsystems' assets (volumes, height maps), by a key of their choosing.
  std::map<std::string, std::shared_ptr<const void>> shared;
};

struct SceneLoadContext {
  std::filesystem::path baseDir;  // folder of the scene file
  SceneAssets* assets = nullptr;
  // A path from the file, resolved against baseDir.
  std::filesystem::path resolve(const std::string& path) const;
};

class SceneSchema {
 public:
  using Parser = std::function<void(JsonObjectReader& component, Registry& registry, Entity entity,
                                    const SceneLoadContext& context)>;

  void add(std::string key, std::string summary, Parser parser);
  const Parser* find(const std::string& key) const;
  // Edit parsers: change an existing component from the members given
  // (the `edits` of a scene with a `base`).
  void addEditor(const std::string& key, Parser editor);
  const Parser* findEditor(const std::string& key) const;
  // What a `base` names ("builtin:<name>"): the scene to start from. Set by
  // content's fullSceneSchema(); without it `base` is an error.
  using BaseResolver = std::function<Result<Registry>(const std::string& base)>;
  void setBaseResolver(BaseResolver resolver) { base_ = std::move(resolver); }
  const BaseResolver& baseResolver() const { return base_; }
  std::vector<std::string> keys() const;
  const std::string& summary(const std::string& key) const;

 private:
  struct Entry {
    std::string summary;
    Parser parser;
    Parser editor;
  };
  std::map<std::string, Entry> entries_;
  BaseResolver base_;
};

// transform, camera, sun, sky, mesh, cameraPath, homogeneousMedium.
void registerEngineComponents(SceneSchema& schema);

Result<Registry> loadScene(const std::filesystem::path& file, const SceneSchema& schema);
Result<Registry> parseScene(const std::string& text, const std::string& fileName, const std::filesystem::path& baseDir,
                            const SceneSchema& schema);

}  // namespace nimbus
