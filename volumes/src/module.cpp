#include "nimbus/volumes/module.h"

#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <set>

#include "nimbus/engine/components.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/volumes/volume_actor.h"
#include "nimbus/volumes/preview_medium.h"
#include "nimbus/volumes/series_store.h"
#include "nimbus/volumes/volume_medium.h"

namespace nimbus {

const std::vector<std::pair<std::string, VolumeRenderMode>>& volumeModeNames() {
  static const std::vector<std::pair<std::string, VolumeRenderMode>> names = {
      {"dvr", VolumeRenderMode::Dvr},   {"isosurface", VolumeRenderMode::Isosurface},
      {"mixed", VolumeRenderMode::Mixed}, {"mip", VolumeRenderMode::Mip},
      {"lmip", VolumeRenderMode::Lmip}, {"bubble", VolumeRenderMode::Bubble},
      {"shear-warp", VolumeRenderMode::ShearWarp}, {"iso-visible", VolumeRenderMode::IsoVisible}};
  return names;
}

namespace {

const std::vector<std::pair<std::string, VolumeRenderMode>>& modeNames() { return volumeModeNames(); }

// A volume actor's transfer function: a file, inline points, or a preset
// mapped onto the data's robust range (0.5th to 99.5th percentile) unless a
// range is given.
std::optional<TransferFunction> readActorTransferFunction(JsonObjectReader& tfr, const VolumeGrid* grid,
                                                          const SceneLoadContext& ctx) {
  std::optional<TransferFunction> tf;
  if (tfr.has("file")) {
    const std::optional<std::string> file = tfr.string("file");
    tfr.finish();
    if (file) {
      Result<TransferFunction> loaded = loadTransferFunction(ctx.resolve(*file));
      if (!loaded)
        for (const Diagnostic& d : loaded.error().diagnostics()) tfr.error("file", d.format());
      else
        tf = *loaded;
    }
  } else {
    const bool presetWithoutRange = tfr.has("preset") && !tfr.has("range");
    tf = readTransferFunction(tfr);
    if (tf && presetWithoutRange && grid) {
      const auto [lo, hi] = grid->robustRange();
      tf = tf->rescaled(0.0, 1.0, lo, hi);
    }
  }
  return tf;
}

std::string modeName(VolumeRenderMode mode) {
  for (const auto& [n, m] : modeNames())
    if (m == mode) return n;
  return "dvr";
}

// The actor's render mode and accuracy and appearance knobs; members not
// given keep a's values (the defaults for a new actor, the current ones in
// an edit).
const std::vector<std::pair<std::string, Classification>>& classificationNames() {
  static const std::vector<std::pair<std::string, Classification>> names = {
      {"preintegrated", Classification::PreintegratedExact},
      {"preintegrated-fast", Classification::PreintegratedFast},
      {"post", Classification::PostClassified}};
  return names;
}
const std::vector<std::pair<std::string, GradientEstimator>>& gradientNames() {
  static const std::vector<std::pair<std::string, GradientEstimator>> names = {
      {"central", GradientEstimator::CentralDifferences},
      {"regression3", GradientEstimator::Regression3},
      {"regression5", GradientEstimator::Regression5}};
  return names;
}

const std::vector<std::pair<std::string, TemporalLeaping>>& temporalLeapingNames() {
  static const std::vector<std::pair<std::string, TemporalLeaping>> names = {
      {"box", TemporalLeaping::Box}, {"intervals", TemporalLeaping::Intervals}, {"runtime", TemporalLeaping::Runtime}};
  return names;
}

const std::vector<std::pair<std::string, ShadingGradient>>& shadingGradientNames() {
  static const std::vector<std::pair<std::string, ShadingGradient>> names = {
      {"precomputed", ShadingGradient::Precomputed},
      {"live-central", ShadingGradient::LiveCentral},
      {"live-opacity", ShadingGradient::LiveOpacity}};
  return names;
}

void readActorKnobs(JsonObjectReader& r, VolumeActor& a) {
  a.mode = readChoice(r, "mode", a.mode, modeNames());
  a.classification = readChoice(r, "classification", a.classification, classificationNames());
  a.stepVoxels = float(r.numberInRange("step", a.stepVoxels, 0.01, 16.0));
  a.tableResolution = int(r.integer("tableResolution", a.tableResolution, 2, 4096));
  a.exactSubdivisions = int(r.integer("exactSubdivisions", a.exactSubdivisions, 1, 64));
  a.terminationTransmittance = float(r.numberInRange("earlyTermination", a.terminationTransmittance, 0.0, 1.0, false, true));
  a.emptySpaceSkipping = r.boolean("accelerate", a.emptySpaceSkipping);
  a.unitDistance = float(r.numberInRange("unitDistance", a.unitDistance, 0.0, 1e9));
  a.emission = float(r.numberInRange("emission", a.emission, 0.0, 1e9));
  a.shading = r.boolean("shading", a.shading);
  a.gradient = readChoice(r, "gradient", a.gradient, gradientNames());
  a.packedGradients = r.boolean("packedGradients", a.packedGradients);
  a.regressionBlend = float(r.numberInRange("regressionBlend", a.regressionBlend, 0.0, 1.0));
  a.specular = float(r.numberInRange("specular", a.specular, 0.0, 100.0));
  a.shadingGradient = readChoice(r, "shadingGradient", a.shadingGradient, shadingGradientNames());
  a.headlight = r.boolean("headlight", a.headlight);
  a.approximateSqrt = r.boolean("approximateSqrt", a.approximateSqrt);
}

// A time-varying actor's series (trle.h): procedural or numbered files,
// played at framesPerSecond against scene time.
void readSeries(JsonObjectReader& r, VolumeActor& a, const SceneLoadContext& ctx, const SeriesSource& source) {
  std::shared_ptr<const VolumeSeries> series = a.series ? a.series->series() : nullptr;
  const size_t errorsBefore = r.diagnostics().count();
  if (auto sr = r.object("series")) {
    SeriesSpec spec;
    spec.procedural = sr->string("procedural").value_or("");
    spec.files = sr->string("files").value_or("");
    spec.nifti = sr->string("nifti").value_or("");
    spec.size = int(sr->integer("size", spec.size, 2, 1024));
    spec.first = int(sr->integer("first", spec.first, 0, 1000000000));
    spec.frames = int(sr->integer("frames", spec.frames, 1, 100000));
    if (const auto empty = sr->number("emptyUpTo")) spec.emptyUpTo = float(*empty);
    if (auto oc = sr->object("outOfCore")) {
      SeriesSpec::OutOfCore o;
      o.folder = oc->string("folder").value_or("");
      o.memoryBudgetMB = oc->numberInRange("memoryBudgetMB", o.memoryBudgetMB, 1.0, 1e6);
      o.spanFrames = int(oc->integer("spanFrames", o.spanFrames, 1, 100000));
      o.blockMB = oc->numberInRange("blockMB", o.blockMB, 0.01, 4096.0);
      oc->finish();
      spec.outOfCore = o;
    }
    const int given = int(!spec.procedural.empty()) + int(!spec.files.empty()) + int(!spec.nifti.empty());
    if (given != 1)
      sr->error("", "give one of 'procedural' (fireball, movingball, lesion), 'files' (a numbered pattern) or 'nifti' (a 4D file)");
    sr->finish();
    // A series described wrongly is not made (an out-of-core one would be
    // written to disk).
    if (given == 1 && source && r.diagnostics().count() == errorsBefore) {
      Result<std::shared_ptr<const VolumeSeries>> made = source(spec, ctx.baseDir);
      if (!made)
        for (const Diagnostic& d : made.error().diagnostics()) r.error("series", d.format());
      else
        series = *made;
    }
  }
  const double fps = r.numberInRange("framesPerSecond", a.series ? a.series->framesPerSecond() : 10.0, 0.0, 1000.0, true);
  const bool loop = r.boolean("loop", a.series ? a.series->loops() : true);
  a.temporalBuffer = r.boolean("temporalBuffer", a.temporalBuffer);
  a.temporalLeaping = readChoice(r, "temporalLeaping", a.temporalLeaping, temporalLeapingNames());
  a.temporalFallback = float(r.numberInRange("temporalFallback", a.temporalFallback, 0.0, 1.0));
  a.temporalBatch = r.boolean("temporalBatch", a.temporalBatch);
  if (series && (r.has("series") || !a.series || fps != a.series->framesPerSecond() || loop != a.series->loops()))
    if (!playSeries(a, series, fps, loop)) r.error("series", "frame 0 does not fit the memory limit");
}

void parseVolumeActor(JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx,
                      const VolumeSource& source, const SeriesSource& seriesSource) {
  VolumeActor a = ctx.start<VolumeActor>(reg, e);
  const bool isNew = !a.grid;
  const size_t before = r.diagnostics().count();
  // The grid: a volume, or a series (time-varying).
  if (r.has("volume") && r.has("series")) r.error("series", "give 'volume' or 'series', not both");
  if (r.has("volume")) a.series.reset();
  if (r.has("series") || (a.series && !r.has("volume"))) readSeries(r, a, ctx, seriesSource);
  if (!r.has("volume") && !r.has("series") && isNew)
    r.error("", "missing key 'volume' (a file, phantom:<name> or mricron:<file>) or 'series' (time-varying)");
  if (const auto spec = r.string("volume")) {
    const std::string key = "volume/" + ctx.resolve(*spec).string();
    auto it = ctx.assets->shared.find(key);
    if (it != ctx.assets->shared.end()) {
      a.grid = std::static_pointer_cast<const VolumeGrid>(it->second);
    } else {
      Result<std::shared_ptr<VolumeGrid>> g = source(*spec, ctx.baseDir);
      if (!g) {
        for (const Diagnostic& d : g.error().diagnostics()) r.error("volume", d.format());
      } else {
        a.grid = *g;
        ctx.assets->shared[key] = a.grid;
      }
    }
  }
  if (r.has("transferFunction")) {
    if (auto tfr = r.object("transferFunction"))
      if (std::optional<TransferFunction> tf = readActorTransferFunction(*tfr, a.grid.get(), ctx))
        a.transferFunction = std::make_shared<TransferFunction>(*tf);
  } else if (a.grid && isNew) {
    // A new actor without one: grey over the data's robust range. (An edit
    // that gives a new volume keeps the transfer function in force.)
    const auto [lo, hi] = a.grid->robustRange();
    a.transferFunction = std::make_shared<TransferFunction>(transferFunctionPreset("grey-ramp")->rescaled(0.0, 1.0, lo, hi));
  }
  readActorKnobs(r, a);
  // Live editing (erosion.h): the actor's own copy of the data, its range fixed.
  const bool editable = r.boolean("editable", a.edits != nullptr);
  if (editable && a.series) r.error("editable", "a time-varying actor (series) cannot be editable: each frame replaces its voxels");
  a.stillViewBuffer = r.boolean("stillViewBuffer", a.stillViewBuffer);
  if (a.stillViewBuffer && a.series) r.error("stillViewBuffer", "a time-varying actor has its T-Buffer already ('temporalBuffer')");
  if (a.stillViewBuffer && editable) r.error("stillViewBuffer", "an editable actor's grid changes as it is edited: it keeps no answers");
  const std::optional<double> empty = r.number("emptyValue");
  if (!editable) {
    a.edits.reset();
    a.valueRange.reset();
  } else if (a.grid && (!a.edits || r.has("volume") || empty)) {
    makeEditable(a, empty ? std::optional<float>(float(*empty)) : std::nullopt);
  }
  // The range the tables span, fixed: the loaded data's unless given (a
  // scene of saved eroded voxels keeps the range of the data before).
  if (const auto range = r.numbers("valueRange", 2)) {
    if (!editable)
      r.error("valueRange", "only an editable actor has a fixed value range (set \"editable\": true)");
    else if (!(std::isfinite((*range)[0]) && std::isfinite((*range)[1]) && (*range)[0] < (*range)[1]))
      r.error("valueRange", "expected [low, high], finite, low < high");
    else if (a.edits)
      a.valueRange = std::make_pair(float((*range)[0]), float((*range)[1]));
  }
  if (auto path = r.object("erosionPath")) {
    ErosionPath p;
    path->objects("keyframes", [&](JsonObjectReader& k, size_t) {
      const std::optional<double> t = k.number("time");
      const std::optional<vec3> c = k.point("centre");
      if (!t && !k.has("time")) k.error("", "missing key 'time' (seconds)");
      if (!c && !k.has("centre")) k.error("", "missing key 'centre' ([x, y, z] metres, volume space)");
      if (t && !p.keys.empty() && !(*t > p.keys.back().time)) k.error("time", "times must increase");
      k.finish();
      if (t && c) p.keys.push_back(ErosionPath::Key{*t, *c});
    });
    if (!path->has("keyframes")) path->error("", "missing key 'keyframes' ([{time, centre}, ...])");
    p.radius = float(path->numberInRange("radius", p.radius, 0.0, 1e3, true));
    p.falloff = float(path->numberInRange("falloff", p.falloff, 0.0, 1e3));
    p.strength = float(path->numberInRange("strength", p.strength, 0.0, 1.0, true));
    p.rate = path->numberInRange("rate", p.rate, 0.0, 10000.0, true);
    path->finish();
    if (p.keys.size() > 1 && (p.keys.back().time - p.keys.front().time) * p.rate > double(ErosionPath::kMaxBurrs))
      path->error("rate", "the path would apply more than 10^6 burrs ((last time - first time) x rate)");
    if (!p.keys.empty()) {
      a.erosionPath = std::make_shared<const ErosionPath>(std::move(p));
      if (!a.edits && a.grid) makeEditable(a);
    }
  }
  if (a.edits && a.shadingGradient == ShadingGradient::Precomputed)
    r.error("shadingGradient", "an editable actor shades with live gradients (live-central or live-opacity), not precomputed");
  if (r.has("isosurfaces")) a.isosurfaces.clear();
  r.objects("isosurfaces", [&](JsonObjectReader& iso, size_t) {
    Isosurface s;
    if (!iso.has("value")) iso.error("", "missing key 'value'");
    s.value = float(iso.number("value", s.value));
    s.color = iso.nonNegativeVec3("color", s.color);
    s.opacity = float(iso.numberInRange("opacity", s.opacity, 0.0, 1.0));
    iso.finish();
    a.isosurfaces.push_back(s);
  });
  if (a.isosurfaces.size() > 4) r.error("isosurfaces", "at most 4 isosurfaces");
  const bool gridDefaults = a.grid && (isNew || r.has("volume"));  // thresholds from the data
  a.lmipThreshold = float(r.number("lmipThreshold", gridDefaults ? 0.5 * (a.grid->minValue() + a.grid->maxValue()) : a.lmipThreshold));
  a.bubbleOpacity = float(r.numberInRange("bubbleOpacity", a.bubbleOpacity, 0.0, 1e6));
  a.bubbleIsosurface = r.boolean("bubbleIsosurface", a.bubbleIsosurface);
  if (r.has("cuttingPlanes")) a.cuttingPlanes.clear();
  r.objects("cuttingPlanes", [&](JsonObjectReader& c, size_t) {
    CuttingPlane p;
    p.normal = c.vec3Value("normal", p.normal);
    if (glm::length(p.normal) < 1e-6f) c.error("normal", "must not be the zero vector");
    p.offset = float(c.number("offset", p.offset));
    c.finish();
    a.cuttingPlanes.push_back(p);
  });
  if (auto sel = r.object("select")) {
    a.selectValues.reset();
    a.selectRegion.reset();
    if (auto v = sel->numbers("values", 2)) {
      if (!((*v)[0] <= (*v)[1])) sel->error("values", "must be [low, high] with low <= high");
      a.selectValues = std::make_pair(float((*v)[0]), float((*v)[1]));
    }
    if (auto region = sel->object("region")) {
      Aabb box{region->vec3Value("min", vec3(-1e30f)), region->vec3Value("max", vec3(1e30f))};
      if (glm::any(glm::greaterThan(box.min, box.max))) region->error("", "'min' must not exceed 'max' on any axis");
      region->finish();
      a.selectRegion = box;
    }
    sel->finish();
  }
  a.roiThreshold = float(r.number("roiThreshold", gridDefaults ? a.grid->minValue() + 0.05 * (a.grid->maxValue() - a.grid->minValue()) : a.roiThreshold));
  if ((a.mode == VolumeRenderMode::Isosurface || a.mode == VolumeRenderMode::Mixed ||
       a.mode == VolumeRenderMode::IsoVisible) && a.isosurfaces.empty() &&
      r.diagnostics().count() == before)
    r.error("isosurfaces", "mode '" + modeName(a.mode) + "' needs at least one isosurface");
  if (a.mode == VolumeRenderMode::Bubble && a.bubbleIsosurface && a.isosurfaces.empty() && a.grid)
    a.isosurfaces.push_back(Isosurface{0.5f * (a.grid->minValue() + a.grid->maxValue()), vec3(0.9f), 1.0f});
  r.finish();
  if (r.diagnostics().count() == before && a.grid && a.transferFunction) reg.emplace<VolumeActor>(e, std::move(a));
}

bool usesTable(const VolumeActor& a) {
  return (a.mode == VolumeRenderMode::Dvr || a.mode == VolumeRenderMode::Mixed) &&
         a.classification != Classification::PostClassified;
}

// A series actor's T-Buffer (temporalBuffer), or a static one's (stillViewBuffer).
bool wantsTemporalBuffer(const VolumeActor& a) {
  return a.series ? a.temporalBuffer : a.stillViewBuffer && !a.edits;
}

bool needsGradients(const VolumeActor& a) {
  // Live gradients are computed per sample from the data: no gradient volume.
  if (a.edits || a.shadingGradient != ShadingGradient::Precomputed) return false;
  return a.shading || a.gradient != GradientEstimator::CentralDifferences || a.mode == VolumeRenderMode::Isosurface ||
         a.mode == VolumeRenderMode::Mixed || a.mode == VolumeRenderMode::Bubble;
}

// Every member the parser reads but the volume (the source): the transfer
// function inline, in data values.
ComponentMembers writeVolumeActor(const VolumeActor& a) {
  using ojson = nlohmann::ordered_json;
  auto v3 = [](const vec3& v) { return ojson::array({v.x, v.y, v.z}); };
  ojson j;
  if (a.transferFunction) {
    ojson tf = ojson::parse(transferFunctionToJson(*a.transferFunction));
    tf.erase("format");
    j["transferFunction"] = tf;
  }
  j["mode"] = choiceName(a.mode, modeNames());
  j["classification"] = choiceName(a.classification, classificationNames());
  j["step"] = a.stepVoxels;
  j["tableResolution"] = a.tableResolution;
  j["exactSubdivisions"] = a.exactSubdivisions;
  j["earlyTermination"] = a.terminationTransmittance;
  j["accelerate"] = a.emptySpaceSkipping;
  j["unitDistance"] = a.unitDistance;
  j["emission"] = a.emission;
  j["shading"] = a.shading;
  j["gradient"] = choiceName(a.gradient, gradientNames());
  j["packedGradients"] = a.packedGradients;
  j["regressionBlend"] = a.regressionBlend;
  j["specular"] = a.specular;
  j["shadingGradient"] = choiceName(a.shadingGradient, shadingGradientNames());
  j["headlight"] = a.headlight;
  j["approximateSqrt"] = a.approximateSqrt;
  j["isosurfaces"] = ojson::array();
  for (const Isosurface& s : a.isosurfaces)
    j["isosurfaces"].push_back(ojson{{"value", s.value}, {"color", v3(s.color)}, {"opacity", s.opacity}});
  j["lmipThreshold"] = a.lmipThreshold;
  j["bubbleOpacity"] = a.bubbleOpacity;
  j["bubbleIsosurface"] = a.bubbleIsosurface;
  j["cuttingPlanes"] = ojson::array();
  for (const CuttingPlane& p : a.cuttingPlanes) j["cuttingPlanes"].push_back(ojson{{"normal", v3(p.normal)}, {"offset", p.offset}});
  j["roiThreshold"] = a.roiThreshold;
  if (a.selectValues || a.selectRegion) {
    ojson sel = ojson::object();
    if (a.selectValues) sel["values"] = {a.selectValues->first, a.selectValues->second};
    if (a.selectRegion) sel["region"] = {{"min", v3(a.selectRegion->min)}, {"max", v3(a.selectRegion->max)}};
    j["select"] = sel;
  }
  j["editable"] = a.edits != nullptr;
  if (!a.series) j["stillViewBuffer"] = a.stillViewBuffer;
  if (a.edits) j["emptyValue"] = a.edits->emptyValue();
  if (a.edits && a.valueRange) j["valueRange"] = {a.valueRange->first, a.valueRange->second};
  if (a.series) {
    j["framesPerSecond"] = a.series->framesPerSecond();
    j["loop"] = a.series->loops();
    j["temporalBuffer"] = a.temporalBuffer;
    j["temporalLeaping"] = choiceName(a.temporalLeaping, temporalLeapingNames());
    j["temporalFallback"] = a.temporalFallback;
    j["temporalBatch"] = a.temporalBatch;
  }
  if (a.erosionPath) {
    const ErosionPath& p = *a.erosionPath;
    nlohmann::ordered_json keys = nlohmann::ordered_json::array();
    for (const ErosionPath::Key& k : p.keys) keys.push_back({{"time", k.time}, {"centre", {k.centre.x, k.centre.y, k.centre.z}}});
    j["erosionPath"] = {{"keyframes", keys}, {"radius", p.radius}, {"falloff", p.falloff}, {"strength", p.strength}, {"rate", p.rate}};
  }
  return {j, true};
}

}  // namespace

void registerVolumesComponents(SceneSchema& schema, VolumesContent content) {
  const VolumeSource source = content.volume;
  const SeriesSource series = content.series;
  schema.add<VolumeActor>(
      "volumeActor",
      "volume (file | phantom:<name> | mricron:<file>) or series (time-varying), transferFunction, mode (dvr, "
      "isosurface, mixed, mip, lmip, bubble, shear-warp, iso-visible), classification, step, shading, gradient, "
      "isosurfaces, cuttingPlanes, ...",
      [source, series](JsonObjectReader& r, Registry& reg, Entity e, const SceneLoadContext& ctx) {
        parseVolumeActor(r, reg, e, ctx, source, series);
      },
      writeVolumeActor, nlohmann::ordered_json{{"volume", "phantom:sphere"}, {"transferFunction", {{"preset", "ct-bone"}}}});
}

namespace {

// What the view phase prepared for one volume actor: its frame data, and for
// the previews their kind and renderer.
struct PreparedActor {
  VolumeFrameData data;
  std::string previewKind;
  PreviewMedium::Renderer preview;
};

uint64_t entityKey(Entity e) { return (uint64_t(e.generation) << 32) | e.index; }

}  // namespace

std::shared_ptr<VolumeResources> registerVolumesSystems(Engine& engine) {
  auto module = std::make_shared<VolumesModule>();
  engine.install(module);
  return module->resources();
}

ModuleReport VolumesModule::report() const {
  ModuleReport r = resources_->report();
  if (!registry_) return r;
  size_t actors = 0, editable = 0, voxelBytes = 0, rewindBytes = 0, pending = 0, timeVarying = 0, seriesBytes = 0;
  std::set<const void*> held;  // actors may share a grid or a series
  std::string streamed;        // out-of-core series: where they play, what they hold and read
  registry_->view<VolumeActor>().each([&](Entity, const VolumeActor& a) {
    ++actors;
    if (a.edits) ++editable, pending += a.edits->pending(), rewindBytes += a.edits->rewindBytes();
    if (a.grid && held.insert(a.grid.get()).second) voxelBytes += a.grid->voxelCount() * sizeof(float);
    if (a.series) {
      ++timeVarying;
      if (held.insert(a.series->series().get()).second) seriesBytes += a.series->series()->bytesHeld();
      if (const auto* s = dynamic_cast<const StreamedSeries*>(a.series->series().get())) {
        const SeriesStoreStats st = s->stats();
        char line[1200];
        std::snprintf(line, sizeof line,
                      "; series streamed from %s: frame %zu of %zu (span %zu of %zu, %zu blocks), holding %s of its %s budget "
                      "(peak cache %s), %s read in %llu reads, %llu block steps skipped unchanged, %llu from memory",
                      s->folder().string().c_str(), a.series->frame() + 1, s->frames(), a.series->frame() / s->spanFrames() + 1,
                      s->spans(), s->blocks(), formatBytes(s->bytesHeld()).c_str(), formatBytes(s->memoryBudget()).c_str(),
                      formatBytes(st.peakBytesCached).c_str(), formatBytes(st.bytesRead).c_str(), (unsigned long long)st.reads,
                      (unsigned long long)st.blocksSkipped, (unsigned long long)st.cacheHits);
        streamed += line;
        if (const std::string e = s->error(); !e.empty()) streamed += " (a read failed, frames may be stale: " + e + ")";
      }
    }
  });
  if (actors == 0) return r;
  r.summary += "; " + std::to_string(actors) + " actor" + (actors == 1 ? "" : "s") + " (" + std::to_string(editable) +
               " editable) with " + formatBytes(voxelBytes) + " of voxels";
  if (rewindBytes) r.summary += " and " + formatBytes(rewindBytes) + " of loaded data to rewind erosion paths to";
  if (editable) r.summary += ", " + std::to_string(pending) + " burr" + (pending == 1 ? "" : "s") + " pending";
  if (timeVarying)
    r.summary += "; " + std::to_string(timeVarying) + " time-varying, their series encoded in " + formatBytes(seriesBytes);
  r.summary += streamed;
  // The T-Buffers: their brick timelines, the series frames they began and
  // those the low-coherence fallback cast without them; static actors'.
  uint64_t begun = 0, bypassed = 0, timelineBytes = 0, still = 0, entryBytes = 0;
  double fraction = 0.0, timelineMs = 0.0;
  for (const auto& [key, b] : *temporal_) {
    entryBytes += b->bytesHeld();
    if (!b->timeline()) {
      ++still;
      continue;
    }
    begun += b->framesBegun();
    bypassed += b->framesBypassed();
    timelineBytes += b->timeline()->bytes();
    timelineMs += b->timeline()->buildMilliseconds();
    fraction = std::max(fraction, b->lastRecastFraction());
  }
  if (!temporal_->empty()) {
    char line[240];
    std::snprintf(line, sizeof line, "; %zu T-Buffer%s holding %s (brick timelines %s, built in %.0f ms", temporal_->size(),
                  temporal_->size() == 1 ? "" : "s", formatBytes(entryBytes).c_str(), formatBytes(timelineBytes).c_str(),
                  timelineMs);
    r.summary += line;
    if (still) r.summary += "; " + std::to_string(still) + " of static actors";
    std::snprintf(line, sizeof line, "): %llu series frames, ", (unsigned long long)begun);
    r.summary += line;
    if (bypassed == 0) {
      r.summary += "all through the buffer";
    } else {
      std::snprintf(line, sizeof line, "%llu cast every pixel without it (low coherence: %.0f %% of its pixels recast)",
                    (unsigned long long)bypassed, 100.0 * fraction);
      r.summary += line;
    }
  }
  return r;
}

void VolumesModule::install(Engine& engine) {
  registry_ = &engine.registry();
  const std::shared_ptr<VolumeResources> resources = resources_;
  // Live-edited actors (erosion.h): the burrs their tools submitted since
  // the last frame, applied before this frame's view and render.
  engine.systems().add<VolumeActor>("volumeEdits", [](Registry& registry, const FrameTime& time, Profiler& profiler) {
    size_t applied = 0, seriesVoxels = 0;
    registry.view<VolumeActor>().each([&](Entity, VolumeActor& a) {
      // Time-varying actors (trle.h): the frame of this scene time.
      if (a.series && a.series->grid()) {
        seriesVoxels += a.series->show(time.seconds);
        a.grid = a.series->grid();
      }
      if (!a.edits) return;
      if (a.erosionPath) applied += a.edits->followPath(*a.erosionPath, time.seconds);
      applied += a.edits->apply();
    });
    profiler.counter("volumes/editsApplied", double(applied));
    profiler.counter("volumes/seriesVoxels", double(seriesVoxels));  // voxels a new series frame wrote
  });
  // What the view phase prepared for each volume actor (below).
  auto actors = std::make_shared<std::map<uint64_t, PreparedActor>>();
  // Every frame, before the view's preparers use it: drop what the previous frame did not use.
  engine.addViewPreparer("unusedVolumeData", [resources, actors](const Registry&, const FrameDescription&, Profiler&) {
    resources->beginFrame();
    actors->clear();
  });
  // The view: each actor's derived data (tables, gradients, bricks, masks,
  // the previews' renderers), built on first use and kept by the cache;
  // the frame's proxy data per actor.
  auto temporal = temporal_;
  engine.addViewPreparer<VolumeActor>("volumeData", [resources, actors, temporal](const Registry& registry,
                                                                                  const FrameDescription& frame,
                                                                                  Profiler& profiler) {
    const auto view = registry.view<VolumeActor>();
    for (auto it = temporal->begin(); it != temporal->end();) {
      const Entity owner{uint32_t(it->first & 0xffffffffu), uint32_t(it->first >> 32)};
      const VolumeActor* a = registry.alive(owner) ? registry.tryGet<VolumeActor>(owner) : nullptr;
      it = a && wantsTemporalBuffer(*a) ? std::next(it) : temporal->erase(it);
    }
    const VolumeRenderOptions* options = registry.findContext<VolumeRenderOptions>();
    view.each([&](Entity e, const VolumeActor& a) {
      if (!a.grid || !a.transferFunction) return;
      VolumeFrameData d;
      d.actor = a;
      d.reference = options && options->reference;
      const Transform* t = registry.tryGet<Transform>(e);
      const mat4 placement = t ? t->matrix() : mat4(1.0f);
      const VolumeGrid& grid = *a.grid;
      d.worldFromIndex = placement * glm::translate(mat4(1.0f), -0.5f * grid.extent()) * glm::scale(mat4(1.0f), grid.spacing());
      d.voxelWorld = INFINITY;
      for (int axis = 0; axis < 3; ++axis) d.voxelWorld = std::min(d.voxelWorld, glm::length(vec3(d.worldFromIndex[axis])));
      if (!(d.voxelWorld > 0.0f) || !std::isfinite(d.voxelWorld)) return;  // degenerate placement
      d.stepWorld = a.stepVoxels * d.voxelWorld;
      d.unitDistance = a.unitDistance > 0.0f ? a.unitDistance : d.voxelWorld;
      d.sun = frame.sun;
      d.sky = frame.sky;
      // Paper 003's value selection: the transfer function is zero outside.
      if (a.selectValues)
        d.actor.transferFunction = std::make_shared<TransferFunction>(
            a.transferFunction->windowed(a.selectValues->first, a.selectValues->second));
      const TransferFunction& tf = *d.actor.transferFunction;
      if (usesTable(a) && !d.reference) {
        PreintegrationParams p;
        p.resolution = a.tableResolution;
        p.valueMin = a.valueRange ? a.valueRange->first : grid.minValue();
        p.valueMax = a.valueRange ? a.valueRange->second : grid.maxValue();
        p.method = a.classification == Classification::PreintegratedExact ? PreintegrationMethod::Exact
                                                                          : PreintegrationMethod::Fast;
        p.exactSubdivisions = a.exactSubdivisions;
        d.table = resources->table(tf, p, double(d.stepWorld) / double(d.unitDistance), profiler);
      }
      if (needsGradients(a)) d.gradients = resources->gradients(a.grid, a.gradient, a.packedGradients, profiler);
      // The kernels' narrow copy of a static grid (an edited or played grid
      // changes every frame), for the modes whose kernels read it: DVR with
      // a table and without the regression's filtered values, MIP, LMIP.
      const bool filtered = d.gradients && !d.gradients->filtered.empty();
      const bool kernelReads = (a.mode == VolumeRenderMode::Dvr && d.table && !filtered) ||
                               a.mode == VolumeRenderMode::Mip || a.mode == VolumeRenderMode::Lmip;
      if (kernelReads && !d.reference && !a.edits && !a.series) d.compact = resources->compactVoxels(a.grid, profiler);
      const bool ray = a.mode == VolumeRenderMode::Dvr || a.mode == VolumeRenderMode::Isosurface || a.mode == VolumeRenderMode::Mixed;
      if (a.emptySpaceSkipping && !d.reference && ray) {
        d.bricks = resources->bricks(a.grid, profiler);
        std::shared_ptr<const std::vector<uint8_t>> dvrEmpty;
        if (a.mode != VolumeRenderMode::Isosurface) dvrEmpty = resources->emptyBricks(a.grid, tf, d.table, profiler);
        if (a.mode == VolumeRenderMode::Dvr) {
          d.emptyBricks = dvrEmpty;
        } else {
          // A brick holding an iso value (or, in mixed mode, visible volume) is not empty.
          auto mask = std::make_shared<std::vector<uint8_t>>(d.bricks->minValue.size(), 1);
          for (size_t i = 0; i < mask->size(); ++i) {
            bool e2 = dvrEmpty ? (*dvrEmpty)[i] != 0 : true;
            for (const Isosurface& iso : a.isosurfaces)
              if (iso.value >= d.bricks->minValue[i] && iso.value <= d.bricks->maxValue[i]) e2 = false;
            (*mask)[i] = e2;
          }
          d.emptyBricks = mask;
        }
      }
      if (a.emptySpaceSkipping && !d.reference && (a.mode == VolumeRenderMode::Mip || a.mode == VolumeRenderMode::Lmip)) {
        d.bricks = resources->bricks(a.grid, profiler, 4, true);  // finer bricks, with the fast MIP's bound
      }
      if (a.mode == VolumeRenderMode::ShearWarp && !d.reference) {
        // Volume space is the grid before the actor's placement: its unit distance scales by the placement.
        const float volumeScale = d.voxelWorld / std::min({grid.spacing().x, grid.spacing().y, grid.spacing().z});
        auto sw = resources->shearWarp(a.grid, d.actor.transferFunction, d.unitDistance / volumeScale, profiler);  // selectValues applied
        const bool skip = a.emptySpaceSkipping;
        const float cut = a.terminationTransmittance;
        (*actors)[entityKey(e)] = PreparedActor{std::move(d), "volumeShearWarp", [sw, skip, cut](const OrthoView& v) {
          return sw->render(v, ShearWarpShading::Blend, skip, cut);
        }};
        return;
      }
      if (a.mode == VolumeRenderMode::IsoVisible && !d.reference) {
        auto iso = resources->visibleIso(a.grid, a.isosurfaces.front().value, a.gradient, profiler);
        const std::vector<CuttingPlane> planes = a.cuttingPlanes;
        const float roi = a.roiThreshold;
        (*actors)[entityKey(e)] = PreparedActor{std::move(d), "volumeIsoVisible", [iso, planes, roi](const OrthoView& v) {
          return iso->render(v, planes, roi);
        }};
        return;
      }
      if (wantsTemporalBuffer(a) && !d.reference) {
        std::shared_ptr<TemporalBuffer>& b = (*temporal)[entityKey(e)];
        if (!b) b = std::make_shared<TemporalBuffer>();
        d.temporal = b;
      }
      (*actors)[entityKey(e)] = PreparedActor{std::move(d), "", nullptr};
    });
  });
  // The frame: one medium per prepared actor.
  engine.addExtractor("volumeActors", [actors](const Registry& registry, FrameDescription& frame, Profiler&) {
    registry.view<VolumeActor>().each([&](Entity e, const VolumeActor&) {
      const auto it = actors->find(entityKey(e));
      if (it == actors->end()) return;
      const PreparedActor& p = it->second;
      if (p.preview)
        frame.media.push_back(std::make_unique<PreviewMedium>(p.data, p.previewKind, p.preview));
      else
        frame.media.push_back(std::make_unique<VolumeMedium>(p.data));
      frame.media.back()->setEntity(e.index);
    });
  });
}

}  // namespace nimbus
