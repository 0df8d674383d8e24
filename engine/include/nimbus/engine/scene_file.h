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
// Edits (and a scene's `edits`) change a component in place: its parser
// starts from the entity's current component (SceneLoadContext::editing),
// so members not given keep their values and a component made from a
// source (a volume, a mesh, a height field) keeps it unless a new one is
// given. `"<key>": null` in an edit removes the component, `"remove": true`
// the entity; a based scene may add entities in `entities`.
//
// Writing: every component registers a writer that gives its members in
// the scene format. What the members cannot say (the file or procedure a
// volume, mesh, cloud or terrain was made from) the loader keeps as loaded
// (SceneSources), and writeScene writes it back, its relative paths made
// relative to the new file's folder. Parse, write and parse again gives the
// same components (tests/engine/test_scene_writer.cpp renders both).
//
// Loading is all-or-nothing: every problem found is reported (file, JSON
// pointer, message) and no registry is returned unless there were none.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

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
  // An edit: parsers start from the entity's current component (start()),
  // and need a source only when the entity has none yet.
  bool editing = false;
  // A path from the file, resolved against baseDir.
  std::filesystem::path resolve(const std::string& path) const;
  // What a parser starts from: the entity's component in an edit, else the defaults.
  template <class T>
  T start(const Registry& registry, Entity e) const {
    if (editing)
      if (const T* t = registry.tryGet<T>(e)) return *t;
    return T{};
  }
};

// A component's members in the scene format, as its writer gives them.
struct ComponentMembers {
  nlohmann::ordered_json json = nlohmann::ordered_json::object();
  // The component holds data made from a source its members do not
  // describe (a file or procedure): writing it needs the source as loaded.
  bool needsSource = false;
};

// The part of each component's JSON its writer does not write (its source),
// as loaded; attached by the loader to entities that have such components.
struct SceneSources {
  static constexpr const char* kName = "sceneSources";
  std::filesystem::path baseDir;  // the folder the sources' relative paths are relative to
  std::map<std::string, nlohmann::ordered_json> members;  // by component key
};

// Numbers that are floats (a component's members) written in the fewest
// digits that read back as the same float (0.2f as 0.2, not
// 0.20000000298023224); the transfer function's doubles stay as they are.
void shortestFloats(nlohmann::ordered_json& json);

class SceneSchema {
 public:
  using Parser = std::function<void(JsonObjectReader& component, Registry& registry, Entity entity,
                                    const SceneLoadContext& context)>;
  template <class T>
  using Writer = std::function<ComponentMembers(const T&)>;

  // A component type: its key, a one-line summary for `nimbus info`, its
  // parser and writer, and an example (what the editor adds: a complete
  // component, with a source where one is needed).
  template <class T>
  void add(std::string key, std::string summary, Parser parser, Writer<T> writer, nlohmann::ordered_json example) {
    Component c;
    c.summary = std::move(summary);
    c.parser = std::move(parser);
    c.write = [writer = std::move(writer)](const Registry& r, Entity e) -> std::optional<ComponentMembers> {
      const T* t = r.tryGet<T>(e);
      if (!t) return std::nullopt;
      ComponentMembers m = writer(*t);
      shortestFloats(m.json);
      return m;
    };
    c.remove = [](Registry& r, Entity e) { r.remove<T>(e); };
    c.copy = [](const Registry& from, Entity e, Registry& to, Entity f) {
      if (const T* t = from.tryGet<T>(e)) to.emplace<T>(f, *t);
    };
    c.example = std::move(example);
    entries_[std::move(key)] = std::move(c);
  }
  // The type-erased operations on one component type.
  struct Component {
    std::string summary;
    Parser parser;
    std::function<std::optional<ComponentMembers>(const Registry&, Entity)> write;  // nullopt: absent
    std::function<void(Registry&, Entity)> remove;
    std::function<void(const Registry&, Entity, Registry&, Entity)> copy;  // if present
    nlohmann::ordered_json example;
  };
  const Component* component(const std::string& key) const;
  const Parser* find(const std::string& key) const;
  // What a `base` names ("builtin:<name>"): the scene to start from. Set by
  // content's fullSceneSchema(); without it `base` is an error.
  using BaseResolver = std::function<Result<Registry>(const std::string& base)>;
  void setBaseResolver(BaseResolver resolver) { base_ = std::move(resolver); }
  const BaseResolver& baseResolver() const { return base_; }
  std::vector<std::string> keys() const;
  const std::string& summary(const std::string& key) const;

 private:
  std::map<std::string, Component> entries_;
  BaseResolver base_;
};

// transform, camera, sun, sky, mesh, cameraPath, homogeneousMedium.
void registerEngineComponents(SceneSchema& schema);

Result<Registry> loadScene(const std::filesystem::path& file, const SceneSchema& schema);

// Changes entity e's component `key` by `members` (all of them, or some) as
// an edit, or removes it when `members` is null. All-or-nothing: on a
// problem (reported with `fileName` and the member's pointer) e is
// unchanged. `baseDir` resolves the paths in members. `rules`, when given,
// receives the rule of every member read (by pointer, "/<key>/<member>").
Status applyComponentEdit(Registry& registry, Entity e, const SceneSchema& schema, const std::string& key,
                          const nlohmann::ordered_json& members, const std::filesystem::path& baseDir,
                          const std::string& fileName = "edit", std::map<std::string, MemberRule>* rules = nullptr);
// Copies entity e's components that the schema knows, and its Name and
// SceneSources, onto entity `to` of `target` (replacing what `to` had).
void copyComponents(const Registry& from, Entity e, Registry& target, Entity to, const SceneSchema& schema);
// Entity e as a scene file's entity object: its name and every component,
// members and source (relative paths made relative to `targetDir`). Fails
// for a component whose source is unknown (made in code, as in the
// built-in scenes: save those as a scene with a base).
Result<nlohmann::ordered_json> writeEntity(const Registry& registry, Entity e, const SceneSchema& schema,
                                           const std::filesystem::path& targetDir);
// The whole scene ("format", "version", "entities"), in creation order.
Result<std::string> writeScene(const Registry& registry, const SceneSchema& schema,
                               const std::filesystem::path& targetDir);
Result<Registry> parseScene(const std::string& text, const std::string& fileName, const std::filesystem::path& baseDir,
                            const SceneSchema& schema);

}  // namespace nimbus
