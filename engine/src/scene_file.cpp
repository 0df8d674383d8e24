#include "nimbus/engine/scene_file.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include <nlohmann/json.hpp>

#include "nimbus/engine/components.h"
#include "nimbus/engine/gltf.h"
#include "nimbus/engine/primitives.h"

namespace nimbus {

std::filesystem::path SceneLoadContext::resolve(const std::string& path) const {
  const std::filesystem::path p(path);
  return p.is_absolute() ? p : baseDir / p;
}

void shortestFloats(nlohmann::ordered_json& json) {
  if (json.is_object()) {
    for (auto it = json.begin(); it != json.end(); ++it)
      if (it.key() != "transferFunction") shortestFloats(it.value());
  } else if (json.is_array()) {
    for (auto& v : json) shortestFloats(v);
  } else if (json.is_number_float()) {
    const double d = json.get<double>();
    const float f = float(d);
    if (double(f) != d || !std::isfinite(f)) return;  // not a float
    char text[32];
    for (int digits = 6; digits <= 9; ++digits) {
      std::snprintf(text, sizeof text, "%.*g", digits, double(f));
      const double shortest = std::strtod(text, nullptr);
      if (float(shortest) == f) {
        json = shortest;
        return;
      }
    }
  }
}

const SceneSchema::Component* SceneSchema::component(const std::string& key) const {
  auto it = entries_.find(key);
  return it == entries_.end() ? nullptr : &it->second;
}

const SceneSchema::Parser* SceneSchema::find(const std::string& key) const {
  const Component* c = component(key);
  return c ? &c->parser : nullptr;
}

std::vector<std::string> SceneSchema::keys() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : entries_) out.push_back(k);
  return out;
}

const std::string& SceneSchema::summary(const std::string& key) const { return entries_.at(key).summary; }

namespace {

using ojson = nlohmann::ordered_json;
ojson array3(const vec3& v) { return ojson::array({v.x, v.y, v.z}); }

// A unit vector or quaternion as given, unless it is off unit length by more
// than rounding (so that writing and reading again changes no bit).
template <class V>
V normalizedOnce(const V& v) {
  const float length = glm::length(v);
  return std::abs(length - 1.0f) <= 4.0f * std::numeric_limits<float>::epsilon() ? v : v / length;
}

void parseTransform(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
  Transform t = ctx.start<Transform>(reg, e);
  const std::optional<vec3> position = r.point("position");
  if (position) t.position = *position;
  int orientations = int(r.has("rotation")) + int(r.has("eulerDegrees")) + int(r.has("lookAt"));
  if (orientations > 1) r.error("", "give at most one of 'rotation', 'eulerDegrees' and 'lookAt'");
  if (const auto q = r.numbers("rotation", 4)) {
    const quat rot{float((*q)[3]), float((*q)[0]), float((*q)[1]), float((*q)[2])};
    if (glm::length(glm::vec4(rot.x, rot.y, rot.z, rot.w)) < 1.0e-6f)
      r.error("rotation", "quaternion [x, y, z, w] must not be zero");
    else
    {
      const glm::vec4 n = normalizedOnce(glm::vec4(rot.x, rot.y, rot.z, rot.w));
      t.rotation = quat(n.w, n.x, n.y, n.z);
    }
  }
  if (const auto euler = r.vec3Value("eulerDegrees")) {
    // Rotations about X, then Y, then Z (world axes): R = Rz * Ry * Rx.
    const vec3 rad = glm::radians(*euler);
    t.rotation = glm::angleAxis(rad.z, vec3(0, 0, 1)) * glm::angleAxis(rad.y, vec3(0, 1, 0)) *
                 glm::angleAxis(rad.x, vec3(1, 0, 0));
  }
  // (After a position that was reported, nothing is looked at from it.)
  const bool positionReported = !position && r.has("position");
  if (const auto target = r.point("lookAt"); target && !positionReported) {
    if (glm::length(*target - t.position) < 1.0e-6f)
      r.error("lookAt", "target coincides with the position");
    else
      t.rotation = lookAtRotation(t.position, *target);
  }
  if (const nlohmann::json* s = r.raw("scale")) {
    if (s->is_number()) {
      const float k = s->get<float>();
      if (!(std::isfinite(k) && k > 0.0f && k <= kMaxCoordinate))
        r.error("scale", "must be a positive number (at most 1e9) or [x, y, z]");
      else
        t.scale = vec3(k);
    } else if (s->is_array() && s->size() == 3 && (*s)[0].is_number() && (*s)[1].is_number() && (*s)[2].is_number()) {
      const vec3 k((*s)[0].get<float>(), (*s)[1].get<float>(), (*s)[2].get<float>());
      if (!(std::isfinite(k.x) && std::isfinite(k.y) && std::isfinite(k.z)) || k.x == 0.0f || k.y == 0.0f ||
          k.z == 0.0f || glm::any(glm::greaterThan(glm::abs(k), vec3(kMaxCoordinate))))
        r.error("scale", "components must be non-zero and at most 1e9 in size");
      else
        t.scale = k;
    } else {
      r.error("scale", "expected a number or an array of 3 numbers");
    }
  }
  r.finish();
  reg.emplace<Transform>(e, t);
}

void parseCamera(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
  Camera c = ctx.start<Camera>(reg, e);
  c.verticalFovDegrees = float(r.numberInRange("fov", c.verticalFovDegrees, 0.0, 180.0, true, true));
  c.nearPlane = float(r.numberInRange("near", c.nearPlane, 0.0, INFINITY, true));
  c.farPlane = float(r.numberInRange("far", c.farPlane, 0.0, INFINITY, true));
  if (c.farPlane <= c.nearPlane) r.error("far", "must be greater than near (" + std::to_string(c.nearPlane) + ")");
  r.finish();
  reg.emplace<Camera>(e, c);
}

void parseSun(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
  Sun s = ctx.start<Sun>(reg, e);
  if (r.has("direction") && (r.has("elevationDegrees") || r.has("azimuthDegrees")))
    r.error("direction", "give either 'direction' or 'elevationDegrees'/'azimuthDegrees', not both");
  if (const auto d = r.vec3Value("direction")) {
    if (glm::length(*d) < 1.0e-6f)
      r.error("direction", "must not be the zero vector");
    else
      s.direction = normalizedOnce(*d);
  }
  if (r.has("elevationDegrees") || r.has("azimuthDegrees")) {
    // Azimuth measured from -Z (north) towards +X (east).
    const float el = glm::radians(float(r.numberInRange("elevationDegrees", 45.0, -90.0, 90.0)));
    const float az = glm::radians(float(r.numberInRange("azimuthDegrees", 0.0, -360.0, 360.0)));
    s.direction = vec3(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
  }
  s.color = r.nonNegativeVec3("color", s.color);
  s.intensity = float(r.numberInRange("intensity", s.intensity, 0.0, kMaxRadiometric));
  s.angularDiameterDegrees = float(r.numberInRange("angularDiameterDegrees", s.angularDiameterDegrees, 0.0, 30.0, true));
  r.finish();
  reg.emplace<Sun>(e, s);
}

void parseSky(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
  Sky s = ctx.start<Sky>(reg, e);
  s.zenithColor = r.nonNegativeVec3("zenithColor", s.zenithColor);
  s.horizonColor = r.nonNegativeVec3("horizonColor", s.horizonColor);
  s.groundColor = r.nonNegativeVec3("groundColor", s.groundColor);
  s.intensity = float(r.numberInRange("intensity", s.intensity, 0.0, kMaxRadiometric));
  s.sunGlow = float(r.numberInRange("sunGlow", s.sunGlow, 0.0, INFINITY));
  r.finish();
  reg.emplace<Sky>(e, s);
}

void parseMesh(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
  const bool hasGltf = r.has("gltf"), hasPrimitive = r.has("primitive");
  if (ctx.editing && !hasGltf && !hasPrimitive && reg.tryGet<Mesh>(e)) {  // nothing else to edit: keep it
    r.finish();
    return;
  }
  if (hasGltf == hasPrimitive) {
    r.error("", "give exactly one of 'gltf' (a file) and 'primitive' (box, sphere or plane)");
    r.finish();
    return;
  }
  std::shared_ptr<const MeshAsset> asset;
  if (hasGltf) {
    const std::optional<std::string> file = r.string("gltf");
    if (file) {
      const std::filesystem::path path = ctx.resolve(*file);
      std::error_code ec;
      const std::string key = std::filesystem::weakly_canonical(path, ec).string();
      auto it = ctx.assets->meshes.find(key);
      if (it != ctx.assets->meshes.end()) {
        asset = it->second;
      } else {
        Result<std::shared_ptr<MeshAsset>> loaded = loadGltf(path);
        if (!loaded) {
          for (const Diagnostic& d : loaded.error().diagnostics())
            r.error("gltf", d.format());
        } else {
          asset = *loaded;
          ctx.assets->meshes[key] = asset;
        }
      }
    }
  } else {
    const std::string kind = r.choice("primitive", "box", {"box", "sphere", "plane"});
    const vec3 color = r.nonNegativeVec3("color", vec3(0.8f));
    const vec4 base(color, 1.0f);
    std::shared_ptr<MeshAsset> made;
    if (kind == "sphere") {
      made = makeSphereMesh(base, int(r.integer("segments", 48, 3, 1024)));
    } else if (kind == "plane") {
      made = makePlaneMesh(base, int(r.integer("subdivisions", 1, 1, 4096)));
    } else {
      made = makeBoxMesh(base);
    }
    if (auto checker = r.object("checker")) {
      const vec3 other = checker->nonNegativeVec3("color", color * 0.5f);
      const int cells = int(checker->integer("cells", 8, 1, 4096));
      checker->finish();
      // Checker colours are the material colours; the factor becomes white.
      made->materials[0].baseColorTexture = makeCheckerTexture(color, other, cells);
      made->materials[0].baseColorFactor = vec4(1.0f);
    }
    asset = made;
  }
  r.finish();
  if (asset) reg.emplace<Mesh>(e, Mesh{asset});
}

void parseCameraPathComponent(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
  if (ctx.editing && !r.has("file") && !r.has("keyframes")) {  // the clamp alone
    CameraPath* p = reg.tryGet<CameraPath>(e);
    if (p && p->curve) {
      std::optional<float> clamp = p->curve->clampAboveTerrain();
      if (r.has("clampAboveTerrain")) clamp = float(r.numberInRange("clampAboveTerrain", 0.0, 0.0, 1e5));
      r.finish();
      auto curve = std::make_shared<CameraPathCurve>(*p->curve);
      curve->setClampAboveTerrain(clamp);
      p->curve = curve;
      return;
    }
  }
  if (r.has("file") == r.has("keyframes")) {
    r.error("", "give exactly one of 'file' (a camera path file) and 'keyframes' (inline)");
    r.finish();
    return;
  }
  std::optional<CameraPathCurve> curve;
  if (r.has("file")) {
    const std::optional<std::string> file = r.string("file");
    std::optional<float> clamp;
    if (r.has("clampAboveTerrain")) clamp = float(r.numberInRange("clampAboveTerrain", 0.0, 0.0, 1e5));
    r.finish();
    if (!file) return;
    Result<CameraPathCurve> loaded = loadCameraPath(ctx.resolve(*file));
    if (!loaded) {
      for (const Diagnostic& d : loaded.error().diagnostics()) r.error("file", d.format());
      return;
    }
    curve = std::move(loaded).value();
    if (clamp) curve->setClampAboveTerrain(clamp);
  } else {
    curve = readCameraPath(r);  // consumes keyframes and reports unknown keys
  }
  if (curve) reg.emplace<CameraPath>(e, CameraPath{std::make_shared<CameraPathCurve>(std::move(*curve))});
}

void parseHomogeneousMedium(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
  HomogeneousMedium m = ctx.start<HomogeneousMedium>(reg, e);
  m.sigmaT = float(r.numberInRange("sigmaT", m.sigmaT, 0.0, 1.0e30));
  m.emission = r.nonNegativeVec3("emission", m.emission);
  r.finish();
  reg.emplace<HomogeneousMedium>(e, m);
}

// Writers: every member the parser reads, in its canonical form.
ComponentMembers writeTransform(const Transform& t) {
  return {ojson{{"position", array3(t.position)},
                {"rotation", {t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w}},
                {"scale", array3(t.scale)}}};
}
ComponentMembers writeCamera(const Camera& c) {
  return {ojson{{"fov", c.verticalFovDegrees}, {"near", c.nearPlane}, {"far", c.farPlane}}};
}
ComponentMembers writeSun(const Sun& s) {
  return {ojson{{"direction", array3(s.direction)},
                {"color", array3(s.color)},
                {"intensity", s.intensity},
                {"angularDiameterDegrees", s.angularDiameterDegrees}}};
}
ComponentMembers writeSky(const Sky& s) {
  return {ojson{{"zenithColor", array3(s.zenithColor)},
                {"horizonColor", array3(s.horizonColor)},
                {"groundColor", array3(s.groundColor)},
                {"intensity", s.intensity},
                {"sunGlow", s.sunGlow}}};
}
ComponentMembers writeMesh(const Mesh&) { return {ojson::object(), true}; }  // all of it is the source
ComponentMembers writeCameraPath(const CameraPath& p) {
  if (!p.curve) return {};
  ojson j = ojson::parse(cameraPathToJson(*p.curve));
  j.erase("format");
  j.erase("version");
  return {j};
}
ComponentMembers writeHomogeneousMedium(const HomogeneousMedium& m) {
  return {ojson{{"sigmaT", m.sigmaT}, {"emission", array3(m.emission)}}};
}

}  // namespace

void registerEngineComponents(SceneSchema& schema) {
  schema.add<Transform>("transform", "position, rotation | eulerDegrees | lookAt, scale", parseTransform,
                        writeTransform, ojson{{"position", {0, 0, 0}}});
  schema.add<Camera>("camera", "perspective camera: fov (degrees), near, far", parseCamera, writeCamera,
                     ojson{{"fov", 50}});
  schema.add<Sun>("sun", "directional light: direction | elevationDegrees + azimuthDegrees, color, intensity",
                  parseSun, writeSun, ojson{{"elevationDegrees", 45}, {"azimuthDegrees", 30}});
  schema.add<Sky>("sky", "analytic sky: zenithColor, horizonColor, groundColor, intensity, sunGlow", parseSky,
                  writeSky, ojson::object());
  schema.add<Mesh>("mesh", "surface mesh: gltf (file) | primitive (box, sphere, plane) with color, checker",
                   parseMesh, writeMesh, ojson{{"primitive", "box"}, {"color", {0.8, 0.8, 0.8}}});
  schema.add<CameraPath>("cameraPath", "camera path: file | keyframes, clampAboveTerrain (metres)",
                         parseCameraPathComponent, writeCameraPath,
                         ojson{{"keyframes", ojson::array({ojson{{"time", 0}, {"position", {0, 2, 10}}, {"lookAt", {0, 0, 0}}},
                                                           ojson{{"time", 10}, {"position", {10, 2, 0}}, {"lookAt", {0, 0, 0}}}})}});
  schema.add<HomogeneousMedium>("homogeneousMedium",
                                "box of constant extinction: sigmaT (per metre), emission (per metre)",
                                parseHomogeneousMedium, writeHomogeneousMedium, ojson{{"sigmaT", 0.1}});
}

namespace {

// Relative paths in a source that name existing files, made relative to
// `targetDir` (strings that are not files, like "phantom:sphere", stay).
void rebasePaths(nlohmann::ordered_json& j, const std::filesystem::path& from, const std::filesystem::path& targetDir) {
  if (j.is_object() || j.is_array()) {
    for (auto& v : j) rebasePaths(v, from, targetDir);
    return;
  }
  if (!j.is_string()) return;
  const std::filesystem::path p(j.get<std::string>());
  std::error_code ec;
  if (p.empty() || p.is_absolute() || !std::filesystem::is_regular_file(from / p, ec)) return;
  const std::filesystem::path abs = std::filesystem::weakly_canonical(from / p, ec);
  const std::filesystem::path dir = std::filesystem::weakly_canonical(targetDir.empty() ? "." : targetDir, ec);
  std::filesystem::path rel = abs.lexically_relative(dir);
  j = (rel.empty() ? abs : rel).generic_string();
}


// Parses one component of entity e; in a normal load, keeps what its writer
// cannot write (its source) in the entity's SceneSources.
void parseComponent(const SceneSchema::Component& c, const std::string& key, JsonObjectReader& reader,
                    const nlohmann::json& loaded, Registry& registry, Entity e, const SceneLoadContext& ctx) {
  const size_t before = reader.diagnostics().count();
  c.parser(reader, registry, e, ctx);
  if (reader.diagnostics().count() != before) return;
  const std::optional<ComponentMembers> written = c.write(registry, e);
  if (!written || !written->needsSource || !loaded.is_object()) return;
  ojson source = ojson::object();
  for (auto it = loaded.begin(); it != loaded.end(); ++it)
    if (!written->json.contains(it.key())) source[it.key()] = ojson::parse(it.value().dump());
  SceneSources* sources = registry.tryGet<SceneSources>(e);
  // An edit that gives no source keeps the one the component was made from.
  if (ctx.editing && source.empty() && sources && sources->members.count(key)) return;
  if (!sources) sources = &registry.emplace<SceneSources>(e, SceneSources{ctx.baseDir, {}});
  rebasePaths(source, ctx.baseDir, sources->baseDir);  // (an edit from another folder)
  sources->members[key] = std::move(source);
}

// The components of one entity object, in the schema's order (deterministic
// and independent of the key order in the file); in an edit, null removes.
void parseComponents(JsonObjectReader& entity, const nlohmann::json& object, Registry& registry, Entity e,
                     const SceneSchema& schema, const SceneLoadContext& ctx) {
  for (const std::string& key : schema.keys()) {
    if (!entity.has(key)) continue;
    const SceneSchema::Component& c = *schema.component(key);
    if (ctx.editing && object.at(key).is_null()) {
      (void)entity.raw(key);
      c.remove(registry, e);
      if (SceneSources* s = registry.tryGet<SceneSources>(e)) s->members.erase(key);
      continue;
    }
    std::optional<JsonObjectReader> component = entity.object(key);  // a non-object is reported
    if (component && object.at(key).is_object()) parseComponent(c, key, *component, object.at(key), registry, e, ctx);
  }
  // A camera path supplies its entity's transform: no dummy one is needed.
  if (const CameraPath* p = registry.tryGet<CameraPath>(e); p && p->curve && !registry.tryGet<Transform>(e)) {
    const CameraPose start = p->curve->evaluate(p->curve->startTime());
    registry.emplace<Transform>(e, Transform{start.position, start.rotation, vec3(1.0f)});
  }
}

// Entities of a scene file's `entities` array, created in order.
void parseEntities(JsonObjectReader& root, const nlohmann::json& rootJson, Registry& registry, const SceneSchema& schema,
                   const SceneLoadContext& ctx) {
  root.objects("entities", [&](JsonObjectReader& entity, size_t i) {
    const Entity e = registry.create();
    if (const auto name = entity.string("name")) registry.emplace<Name>(e, Name{*name});
    parseComponents(entity, rootJson.at("entities").at(i), registry, e, schema, ctx);
    entity.finish();  // anything left is not a component we know
  });
}

}  // namespace

Result<Registry> parseScene(const std::string& text, const std::string& fileName, const std::filesystem::path& baseDir,
                            const SceneSchema& schema) {
  Result<std::shared_ptr<JsonDocument>> doc = JsonDocument::parse(text, fileName);
  if (!doc) return doc.error();
  JsonDiagnostics diag(fileName);
  const nlohmann::json& rootJson = (*doc)->root();
  JsonObjectReader root(rootJson, "", diag);
  if (root.has("format") && root.string("format", "") != "nimbus-scene")
    root.error("format", "expected \"nimbus-scene\"");
  (void)root.integer("version", 1, 1, 1);
  Registry registry;
  SceneAssets assets;
  SceneLoadContext ctx{baseDir, &assets};
  if (root.has("base")) {
    // A built-in scene with edits.
    const std::optional<std::string> base = root.string("base");  // a non-string is reported
    Result<Registry> start = Error("", "", "");
    if (!base) {
    } else if (!schema.baseResolver()) {
      root.error("base", "this program cannot load base scenes");
    } else if (start = schema.baseResolver()(*base); !start) {
      root.error("base", start.error().format());
    }
    if (!start) {
      (void)root.raw("edits");  // not read without a base: no "unknown key" on top
      (void)root.raw("entities");
    } else {
      registry = std::move(start).value();
      const std::vector<Entity> entities = registry.entities();
      std::vector<Entity> removed;
      SceneLoadContext editCtx = ctx;
      editCtx.editing = true;
      root.objects("edits", [&](JsonObjectReader& edit, size_t i) {
        const int64_t index = edit.integer("entity", -1, 0, int64_t(entities.size()) - 1);
        if (index < 0) {
          if (!edit.has("entity")) edit.error("", "missing key 'entity' (the entity's index in the base scene)");
          return;
        }
        const Entity e = entities[size_t(index)];
        if (const std::optional<std::string> name = edit.string("name")) {
          const Name* n = registry.tryGet<Name>(e);
          if (!n || n->value != *name)
            edit.error("name", "entity " + std::to_string(index) + " of " + *base + " is '" + (n ? n->value : "") +
                                   "', not '" + *name + "' (the built-in scene changed?)");
        }
        if (edit.boolean("remove", false)) removed.push_back(e);
        parseComponents(edit, rootJson.at("edits").at(i), registry, e, schema, editCtx);
        edit.finish();
      });
      // Added entities, after the base's (indices stay those of the base).
      parseEntities(root, rootJson, registry, schema, ctx);
      for (Entity e : removed) registry.destroy(e);
    }
    root.finish();
    if (!diag.ok()) return diag.errors();
    return registry;
  }
  if (!root.has("entities")) root.error("", "missing key 'entities' (an array of entity objects)");

  const std::vector<std::string> known = [&] {
    std::vector<std::string> k = schema.keys();
    k.push_back("name");
    return k;
  }();
  parseEntities(root, rootJson, registry, schema, ctx);
  root.finish();
  if (!diag.ok()) {
    // Unknown component keys are reported by finish() with a suggestion drawn
    // only from the keys that were present; add the component list for them.
    Error out;
    for (Diagnostic d : diag.errors().diagnostics()) {
      const std::string prefix = "unknown key '";
      if (d.message.rfind(prefix, 0) == 0 && d.where.rfind("/entities/", 0) == 0 &&
          std::count(d.where.begin(), d.where.end(), '/') == 3) {
        const std::string key = d.message.substr(prefix.size(), d.message.find('\'', prefix.size()) - prefix.size());
        d.message = "unknown component '" + key + "'";
        const std::string near = closestMatch(key, known);
        if (!near.empty()) d.message += "; did you mean '" + near + "'?";
        std::string list;
        for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
        d.message += " (known: " + list + ")";
      }
      out.add(d);
    }
    return out;
  }
  return registry;
}

Result<Registry> loadScene(const std::filesystem::path& file, const SceneSchema& schema) {
  Result<std::string> text = readTextFile(file);
  if (!text) return text.error();
  return parseScene(*text, file.string(), file.parent_path(), schema);
}

}  // namespace nimbus

namespace nimbus {

void copyComponents(const Registry& from, Entity e, Registry& target, Entity to, const SceneSchema& schema) {
  for (const std::string& key : schema.keys()) {
    const SceneSchema::Component& c = *schema.component(key);
    c.remove(target, to);
    c.copy(from, e, target, to);
  }
  target.remove<Name>(to);
  if (const Name* n = from.tryGet<Name>(e)) target.emplace<Name>(to, *n);
  target.remove<SceneSources>(to);
  if (const SceneSources* s = from.tryGet<SceneSources>(e)) target.emplace<SceneSources>(to, *s);
}

Status applyComponentEdit(Registry& registry, Entity e, const SceneSchema& schema, const std::string& key,
                          const nlohmann::ordered_json& members, const std::filesystem::path& baseDir,
                          const std::string& fileName, std::map<std::string, MemberRule>* rules) {
  const SceneSchema::Component* c = schema.component(key);
  if (!c) return Error(fileName, "", "unknown component '" + key + "'");
  if (!registry.alive(e)) return Error(fileName, "", "the entity no longer exists");
  // On a scratch copy of the entity, so that a failed edit changes nothing.
  Registry scratch;
  const Entity s = scratch.create();
  copyComponents(registry, e, scratch, s, schema);
  const nlohmann::json object = nlohmann::json::parse(nlohmann::ordered_json{{key, members}}.dump());
  JsonDiagnostics diag(fileName);
  diag.recordRules(rules);
  JsonObjectReader reader(object, "", diag);
  SceneAssets assets;
  SceneLoadContext ctx{baseDir, &assets, true};
  parseComponents(reader, object, scratch, s, schema, ctx);
  reader.finish();
  if (!diag.ok()) return diag.errors();
  if (!members.is_null() && !c->write(scratch, s)) return Error(fileName, "/" + key, "the component could not be made");
  copyComponents(scratch, s, registry, e, schema);
  return Ok{};
}

Result<nlohmann::ordered_json> writeEntity(const Registry& registry, Entity e, const SceneSchema& schema,
                                           const std::filesystem::path& targetDir) {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  const Name* name = registry.tryGet<Name>(e);
  if (name) out["name"] = name->value;
  const SceneSources* sources = registry.tryGet<SceneSources>(e);
  Error problems;
  // The transform first (it reads best), then the rest in the schema's order.
  std::vector<std::string> keys = schema.keys();
  std::stable_partition(keys.begin(), keys.end(), [](const std::string& k) { return k == Transform::kName; });
  for (const std::string& key : keys) {
    std::optional<ComponentMembers> written = schema.component(key)->write(registry, e);
    if (!written) continue;
    nlohmann::ordered_json json = std::move(written->json);
    if (written->needsSource) {
      const nlohmann::ordered_json* loaded = nullptr;
      if (sources)
        if (auto it = sources->members.find(key); it != sources->members.end()) loaded = &it->second;
      if (!loaded) {
        problems.add({"", "/" + key,
                      "entity '" + (name ? name->value : std::to_string(e.index)) + "': its " + key +
                          " was made in code, not from a file or a scene's source; save the scene with a base"});
        continue;
      }
      nlohmann::ordered_json source = *loaded;
      rebasePaths(source, sources->baseDir, targetDir);
      for (auto m = source.begin(); m != source.end(); ++m) json[m.key()] = m.value();
    }
    out[key] = std::move(json);
  }
  if (!problems.empty()) return problems;
  return out;
}

Result<std::string> writeScene(const Registry& registry, const SceneSchema& schema,
                               const std::filesystem::path& targetDir) {
  nlohmann::ordered_json entities = nlohmann::ordered_json::array();
  Error problems;
  for (const Entity e : registry.entities()) {
    Result<nlohmann::ordered_json> entity = writeEntity(registry, e, schema, targetDir);
    if (!entity) {
      for (const Diagnostic& d : entity.error().diagnostics())
        problems.add({d.file, "/entities/" + std::to_string(entities.size()) + d.where, d.message});
      continue;
    }
    entities.push_back(std::move(*entity));
  }
  if (!problems.empty()) return problems;
  const nlohmann::ordered_json scene{{"format", "nimbus-scene"}, {"version", 1}, {"entities", std::move(entities)}};
  return scene.dump(2) + "\n";
}

}  // namespace nimbus
