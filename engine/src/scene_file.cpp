#include "nimbus/engine/scene_file.h"

#include <algorithm>

#include <nlohmann/json.hpp>

#include "nimbus/engine/components.h"
#include "nimbus/engine/gltf.h"
#include "nimbus/engine/primitives.h"

namespace nimbus {

std::filesystem::path SceneLoadContext::resolve(const std::string& path) const {
  const std::filesystem::path p(path);
  return p.is_absolute() ? p : baseDir / p;
}

void SceneSchema::add(std::string key, std::string summary, Parser parser) {
  entries_[std::move(key)] = Entry{std::move(summary), std::move(parser)};
}

const SceneSchema::Parser* SceneSchema::find(const std::string& key) const {
  auto it = entries_.find(key);
  return it == entries_.end() ? nullptr : &it->second.parser;
}

void SceneSchema::addEditor(const std::string& key, Parser editor) { entries_.at(key).editor = std::move(editor); }

const SceneSchema::Parser* SceneSchema::findEditor(const std::string& key) const {
  auto it = entries_.find(key);
  return it == entries_.end() || !it->second.editor ? nullptr : &it->second.editor;
}

std::vector<std::string> SceneSchema::keys() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : entries_) out.push_back(k);
  return out;
}

const std::string& SceneSchema::summary(const std::string& key) const { return entries_.at(key).summary; }

namespace {

void parseTransform(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext&) {
  Transform t;
  const std::optional<vec3> position = r.point("position");
  if (position) t.position = *position;
  int orientations = int(r.has("rotation")) + int(r.has("eulerDegrees")) + int(r.has("lookAt"));
  if (orientations > 1) r.error("", "give at most one of 'rotation', 'eulerDegrees' and 'lookAt'");
  if (const auto q = r.numbers("rotation", 4)) {
    const quat rot{float((*q)[3]), float((*q)[0]), float((*q)[1]), float((*q)[2])};
    if (glm::length(glm::vec4(rot.x, rot.y, rot.z, rot.w)) < 1.0e-6f)
      r.error("rotation", "quaternion [x, y, z, w] must not be zero");
    else
      t.rotation = glm::normalize(rot);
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

void parseCamera(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext&) {
  Camera c;
  c.verticalFovDegrees = float(r.numberInRange("fov", c.verticalFovDegrees, 0.0, 180.0, true, true));
  c.nearPlane = float(r.numberInRange("near", c.nearPlane, 0.0, INFINITY, true));
  c.farPlane = float(r.numberInRange("far", c.farPlane, 0.0, INFINITY, true));
  if (c.farPlane <= c.nearPlane) r.error("far", "must be greater than near (" + std::to_string(c.nearPlane) + ")");
  r.finish();
  reg.emplace<Camera>(e, c);
}

void parseSun(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext&) {
  Sun s;
  if (r.has("direction") && (r.has("elevationDegrees") || r.has("azimuthDegrees")))
    r.error("direction", "give either 'direction' or 'elevationDegrees'/'azimuthDegrees', not both");
  if (const auto d = r.vec3Value("direction")) {
    if (glm::length(*d) < 1.0e-6f)
      r.error("direction", "must not be the zero vector");
    else
      s.direction = glm::normalize(*d);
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

void parseSky(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext&) {
  Sky s;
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

void parseHomogeneousMedium(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext&) {
  HomogeneousMedium m;
  m.sigmaT = float(r.numberInRange("sigmaT", m.sigmaT, 0.0, 1.0e30));
  m.emission = r.nonNegativeVec3("emission", m.emission);
  r.finish();
  reg.emplace<HomogeneousMedium>(e, m);
}

}  // namespace

void registerEngineComponents(SceneSchema& schema) {
  schema.add("transform", "position, rotation | eulerDegrees | lookAt, scale", parseTransform);
  schema.add("camera", "perspective camera: fov (degrees), near, far", parseCamera);
  schema.add("sun", "directional light: direction | elevationDegrees + azimuthDegrees, color, intensity",
             parseSun);
  schema.add("sky", "analytic sky: zenithColor, horizonColor, groundColor, intensity, sunGlow", parseSky);
  schema.add("mesh", "surface mesh: gltf (file) | primitive (box, sphere, plane) with color, checker", parseMesh);
  schema.add("cameraPath", "camera path: file | keyframes, clampAboveTerrain (metres)", parseCameraPathComponent);
  schema.add("homogeneousMedium", "box of constant extinction: sigmaT (per metre), emission (per metre)",
             parseHomogeneousMedium);
}

Result<Registry> parseScene(const std::string& text, const std::string& fileName, const std::filesystem::path& baseDir,
                            const SceneSchema& schema) {
  Result<std::shared_ptr<JsonDocument>> doc = JsonDocument::parse(text, fileName);
  if (!doc) return doc.error();
  JsonDiagnostics diag(fileName);
  JsonObjectReader root((*doc)->root(), "", diag);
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
    } else if (root.has("entities")) {
      root.error("entities", "a scene with a 'base' lists 'edits', not 'entities'");
    } else if (start = schema.baseResolver()(*base); !start) {
      root.error("base", start.error().format());
    }
    if (!start) {
      (void)root.raw("edits");  // not read without a base: no "unknown key" on top
    } else {
      registry = std::move(start).value();
      const std::vector<Entity> entities = registry.entities();
      root.objects("edits", [&](JsonObjectReader& edit, size_t) {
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
        for (const std::string& key : schema.keys()) {
          if (!edit.has(key)) continue;
          std::optional<JsonObjectReader> component = edit.object(key);
          const SceneSchema::Parser* editor = schema.findEditor(key);
          (editor ? *editor : *schema.find(key))(*component, registry, e, ctx);
        }
        edit.finish();
      });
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
  root.objects("entities", [&](JsonObjectReader& entity, size_t) {
    const Entity e = registry.create();
    if (const auto name = entity.string("name")) registry.emplace<Name>(e, Name{*name});
    // Components in the order the schema lists them: deterministic and
    // independent of the key order in the file.
    for (const std::string& key : schema.keys()) {
      if (!entity.has(key)) continue;
      std::optional<JsonObjectReader> component = entity.object(key);
      (*schema.find(key))(*component, registry, e, ctx);
    }
    // A camera path supplies its entity's transform: no dummy one is needed.
    if (const CameraPath* p = registry.tryGet<CameraPath>(e); p && p->curve && !registry.tryGet<Transform>(e)) {
      const CameraPose start = p->curve->evaluate(p->curve->startTime());
      registry.emplace<Transform>(e, Transform{start.position, start.rotation, vec3(1.0f)});
    }
    entity.finish();  // anything left is not a component we know
  });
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
