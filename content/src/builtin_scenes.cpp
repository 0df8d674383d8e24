#include "nimbus/content/builtin_scenes.h"

#include "nimbus/volumes/erosion.h"

#include <algorithm>
#include <cmath>
#include <string_view>

#include "nimbus/content/clouds.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/procedural_ground.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/content/path_check.h"
#include "nimbus/content/terrain_sources.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/gltf.h"
#include "nimbus/engine/primitives.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {

namespace embedded {
extern const std::string_view kBoxTexturedGltf;
}

namespace {

Entity named(Registry& r, const std::string& name) {
  const Entity e = r.create();
  r.emplace<Name>(e, Name{name});
  return e;
}

void place(Registry& r, Entity e, const vec3& position, const vec3& scale, const quat& rotation = quat(1, 0, 0, 0)) {
  r.emplace<Transform>(e, Transform{position, rotation, scale});
}

// The MRI head of Debian's mricron-data when installed, else the Shepp-Logan phantom.
VolumeActor headActor(bool shaded, std::string preset = "mri-head") {
  VolumeActor a;
  std::shared_ptr<const VolumeGrid> grid;
  const auto ch2 = mricronTemplate("ch2.nii.gz");
  if (!ch2.empty()) {
    if (auto g = loadVolume(ch2); g.ok()) grid = *g;
  }
  if (!grid) {
    grid = makeSheppLogan(128, 0.2f);
    preset = "ct-soft-tissue";
  }
  a.grid = grid;
  const auto [lo, hi] = grid->robustRange();
  a.transferFunction = std::make_shared<TransferFunction>(transferFunctionPreset(preset)->rescaled(0.0, 1.0, lo, hi));
  a.shading = shaded;
  return a;
}

// The camera entity `cam` follows these keys, starting at the first.
void flyAlong(Registry& r, Entity cam, std::vector<CameraKeyframe> keys, const std::string& name) {
  auto curve = CameraPathCurve::create(std::move(keys), name);
  r.emplace<CameraPath>(cam, CameraPath{std::make_shared<CameraPathCurve>(std::move(curve).value())});
  const CameraPose start = r.get<CameraPath>(cam).curve->evaluate(0.0);
  r.emplace<Transform>(cam, Transform{start.position, start.rotation, vec3(1.0f)});
}

// The sun and half-bright sky of the volume scenes (a sun towards `sunDirection`).
void volumeLights(Registry& r, const vec3& sunDirection) {
  r.emplace<Sun>(named(r, "sun"), Sun{glm::normalize(sunDirection), vec3(1.0f, 0.96f, 0.9f), 2.5f, 0.53f});
  Sky sky;
  sky.intensity = 0.5f;
  r.emplace<Sky>(named(r, "sky"), sky);
}

// NIfTI's RAS axes (z up, y forward) to ours (y up, -z forward).
quat rasToWorld() { return glm::angleAxis(glm::radians(-90.0f), vec3(1, 0, 0)); }

}  // namespace

Registry makeVolumeHeadScene() { return makeVolumeHeadScene(false); }

Registry makeVolumeHeadScene(bool cutaway) {
  Registry r;
  volumeLights(r, vec3(0.6f, 0.7f, 0.4f));
  const Entity head = named(r, "head");
  r.emplace<Transform>(head, Transform{vec3(0.0f), glm::angleAxis(glm::radians(180.0f), vec3(0, 1, 0)) * rasToWorld(), vec3(1.0f)});
  VolumeActor actor = headActor(true, cutaway ? "mri-anatomy" : "mri-head");
  // The cut-away: the subject's right half removed (RAS +x), so the
  // mid-sagittal section faces the camera (world -x).
  if (cutaway) actor.cuttingPlanes.push_back(CuttingPlane{vec3(1, 0, 0), 0.0f});
  r.emplace<VolumeActor>(head, std::move(actor));
  const Entity cam = named(r, "camera");
  r.emplace<Camera>(cam, Camera{35.0f, 0.01f, 50.0f});
  std::vector<CameraKeyframe> keys;
  for (int i = 0; i <= 8; ++i) {
    // The cut-away swings over its cut face (from -60 to +60 degrees around
    // world -x); the whole head orbits.
    const float a = cutaway ? glm::radians(-90.0f + 15.0f * float(i - 4)) : glm::radians(45.0f * float(i));
    keys.push_back(CameraKeyframe{1.0 * i, 0.45f * vec3(std::sin(a), 0.2f, std::cos(a)), std::nullopt, vec3(0.0f)});
  }
  flyAlong(r, cam, std::move(keys), "volume-head orbit");
  return r;
}

// The peer's workload (issue 18, scripts/vtk-peer.py): VTK's
// vtkFixedPointVolumeRayCastMapper on Colin27 (ch2.nii.gz; the Shepp-Logan
// phantom without mricron-data) as its users set it up: a grey ramp from 0
// to 254, opacity points (0, 0), (76.2, 0), (177.8, 0.6), (254, 0.6) per
// voxel, sample distance 0.5 voxel, a 30 degree field of view from 500 mm,
// orbiting the volume's centre in the axial plane at 2 degrees a second
// (`bench --frames 22 --size 512x512` over the 21 s path: 2 degrees a
// frame). Composite is exact pre-integration (VTK's work: every step
// classified over its whole length, not less); shaded adds the lighting
// of a precomputed gradient volume, as VTK's encoded normals; MIP the
// maximum along each ray.
Registry makeVtkPeerScene(VolumeRenderMode mode, bool shaded) {
  Registry r;
  // No sky: a black background, as VTK's. Shading has a sun only.
  if (shaded) r.emplace<Sun>(named(r, "sun"), Sun{glm::normalize(vec3(0.6f, 0.7f, 0.4f)), vec3(1.0f, 0.96f, 0.9f), 2.5f, 0.53f});
  VolumeActor a;
  std::shared_ptr<const VolumeGrid> grid;
  if (const auto ch2 = mricronTemplate("ch2.nii.gz"); !ch2.empty())
    if (auto g = loadVolume(ch2); g.ok()) grid = *g;
  if (!grid) grid = makeSheppLogan(128, 0.2f);
  const float lo = grid->minValue(), hi = grid->maxValue();
  const double s = hi > lo ? (double(hi) - double(lo)) / 254.0 : 1.0;  // the phantom's range mapped onto 0..254
  auto v = [&](double x) { return double(lo) + s * x; };
  a.grid = grid;
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{v(0.0), vec3(0.0f)}, {v(254.0), vec3(1.0f)}}, {{v(0.0), 0.0}, {v(76.2), 0.0}, {v(177.8), 0.6}, {v(254.0), 0.6}}));
  a.mode = mode;
  a.stepVoxels = 0.5f;
  a.shading = shaded;
  // VTK's early termination: its fixed-point mapper stops a ray once the
  // remaining opacity, 15-bit fixed point (0x7fff = 1), falls below 0xff
  // (vtkFixedPointVolumeRayCastHelper.h, CompositeColorAndCheckEarlyTermination),
  // where nimbus's default stops at 1/512. The same work as VTK's, not less.
  a.terminationTransmittance = kVtkTerminationTransmittance;
  const Entity e = named(r, "colin27");
  r.emplace<Transform>(e, Transform{vec3(0.0f), rasToWorld(), vec3(1.0f)});
  r.emplace<VolumeActor>(e, std::move(a));
  const Entity cam = named(r, "camera");
  r.emplace<Camera>(cam, Camera{30.0f, 0.01f, 50.0f});
  std::vector<CameraKeyframe> keys;
  for (int i = 0; i <= 21; ++i) {  // 2 degrees a second; RAS posterior (world +z) first, as the script
    const float angle = glm::radians(2.0f * float(i));
    keys.push_back(CameraKeyframe{double(i), 0.5f * vec3(std::sin(angle), 0.0f, std::cos(angle)), std::nullopt, vec3(0.0f)});
  }
  flyAlong(r, cam, std::move(keys), "vtk orbit");
  return r;
}

Registry makeLiveEditScene() {
  Registry r;
  volumeLights(r, vec3(0.5f, 0.8f, 0.5f));
  // Paper 002's case: the temporal-bone phantom (256 x 256 x 128, 0.3 mm),
  // drilled from its top face into the bone over 8 s.
  {
    const Entity e = named(r, "temporal bone");
    place(r, e, vec3(-0.1f, 0.0f, 0.0f), vec3(2.0f), rasToWorld());  // twice its size, beside the head
    VolumeActor a;
    a.grid = makeTemporalBonePhantom();
    a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
        {{0.0, vec3(0.0f)}, {60.0, vec3(0.85f, 0.55f, 0.45f)}, {220.0, vec3(1.0f, 0.97f, 0.9f)}, {255.0, vec3(1.0f)}},
        {{0.0, 0.0}, {40.0, 0.0}, {70.0, 0.01}, {150.0, 0.04}, {200.0, 0.7}, {255.0, 0.9}}));
    a.shading = true;
    makeEditable(a);  // live-opacity shading (paper 002), no gradient volume
    ErosionPath path;
    path.keys = {{0.0, vec3(0.0f, 0.004f, 0.019f)}, {4.0, vec3(0.006f, 0.0f, 0.004f)}, {8.0, vec3(-0.004f, -0.006f, -0.004f)}};
    path.radius = 0.0025f;
    path.falloff = 0.0008f;
    path.strength = 0.3f;
    a.erosionPath = std::make_shared<const ErosionPath>(std::move(path));
    r.emplace<VolumeActor>(e, std::move(a));
  }
  // The MRI head of mricron-data (or a phantom), carved from its right side.
  {
    const Entity e = named(r, "head");
    place(r, e, vec3(0.12f, 0.0f, 0.0f), vec3(1.0f), glm::angleAxis(glm::radians(180.0f), vec3(0, 1, 0)) * rasToWorld());
    VolumeActor a = headActor(true);
    makeEditable(a);
    ErosionPath path;
    path.keys = {{0.0, vec3(0.02f, 0.0f, 0.095f)}, {8.0, vec3(0.02f, 0.0f, 0.035f)}};  // down from the crown (RAS +z)
    path.radius = 0.01f;
    path.falloff = 0.003f;
    path.strength = 0.3f;
    a.erosionPath = std::make_shared<const ErosionPath>(std::move(path));
    r.emplace<VolumeActor>(e, std::move(a));
  }
  const Entity cam = named(r, "camera");
  r.emplace<Camera>(cam, Camera{35.0f, 0.01f, 50.0f});
  std::vector<CameraKeyframe> keys;
  for (int i = 0; i <= 8; ++i) {
    const float a = glm::radians(-40.0f + 10.0f * float(i));
    keys.push_back(CameraKeyframe{1.0 * i, vec3(0.02f, 0.0f, 0.0f) + 0.42f * vec3(std::sin(a), 0.75f, std::cos(a)), std::nullopt,
                                  vec3(0.02f, 0.0f, 0.0f)});
  }
  flyAlong(r, cam, std::move(keys), "live-edit swing");
  return r;
}

// A paper 003 phantom played at `fps`, looped: fire colours, shaded from
// live gradients (no gradient volume per frame).
VolumeActor phantomSeriesActor(Result<std::shared_ptr<const TrleSeries>> series, double fps) {
  NIMBUS_CHECK_MSG(series.ok(), series.error().format());
  VolumeActor a;
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{0.0, vec3(0.0f)}, {60.0, vec3(0.9f, 0.25f, 0.05f)}, {160.0, vec3(1.0f, 0.7f, 0.2f)}, {255.0, vec3(1.0f, 1.0f, 0.85f)}},
      {{0.0, 0.0}, {50.0, 0.0}, {80.0, 0.05}, {200.0, 0.4}, {255.0, 0.8}}));
  a.shading = true;
  a.shadingGradient = ShadingGradient::LiveCentral;
  NIMBUS_CHECK(playSeries(a, *series, fps, true));
  return a;
}

// Paper 003's phantoms played as time-varying actors under a slow swing
// (builtin:multiball has them under a still camera, the paper's setting):
// Fireball (100^3, 10 frames, its size) freezing from the outside in at 2
// frames a second, and Movingball (128^3, here 50 frames) crossing its box
// at 5 a second.
Registry makeTimeVaryingScene() {
  Registry r;
  volumeLights(r, vec3(0.5f, 0.8f, 0.6f));
  const Entity fire = named(r, "fireball");
  place(r, fire, vec3(-0.13f, 0.0f, 0.0f), vec3(1.0f));
  r.emplace<VolumeActor>(fire, phantomSeriesActor(makeFireballSeries(100, 10), 2.0));
  const Entity ball = named(r, "movingball");
  place(r, ball, vec3(0.13f, 0.0f, 0.0f), vec3(1.0f));
  r.emplace<VolumeActor>(ball, phantomSeriesActor(makeMovingballSeries(128, 50), 5.0));
  // A slow 10 s swing (both series once: 5 s and 10 s), so that `render
  // --frames N` and the editor's time span the animation.
  const Entity cam = named(r, "camera");
  r.emplace<Camera>(cam, Camera{35.0f, 0.01f, 50.0f});
  std::vector<CameraKeyframe> keys;
  for (int i = 0; i <= 2; ++i) {
    const float a = glm::radians(-8.0f + 8.0f * float(i));
    keys.push_back(CameraKeyframe{5.0 * i, 0.55f * vec3(std::sin(a), 0.22f, std::cos(a)), std::nullopt, vec3(0.0f)});
  }
  flyAlong(r, cam, std::move(keys), "time-varying swing");
  return r;
}

// A still camera at `eye` looking at `target` (the T-Buffer's setting: the
// view stays the same, bit for bit, while the series play). No path: a
// path's interpolation between equal keys can move it by a rounding error.
void stillCamera(Registry& r, const vec3& eye, const vec3& target) {
  const Entity cam = named(r, "camera");
  r.emplace<Camera>(cam, Camera{35.0f, 0.01f, 50.0f});
  r.emplace<Transform>(cam, Transform{eye, lookAtRotation(eye, target), vec3(1.0f)});
}

// Paper 003's multimodal setting on real data (issue 15): Colin27 (the MRI
// head of mricron-data, 181 x 217 x 181 at 1 mm; the Shepp-Logan phantom
// without it) as the static modality, its right half deselected by region,
// and a growing lesion (64^3 at about 1 mm, 20 frames at 2 a second) on its
// own grid, turned and placed in the right hemisphere: not aligned with
// the head's. Each has its transfer function; the lesion's selects its
// values 30-255. The compositor fuses them where they overlap
// (extinctions add). A still camera: the lesion's T-Buffer recasts what
// its growth can change, the head's keeps its pixels.
Registry makeMultimodalScene() {
  Registry r;
  volumeLights(r, vec3(0.6f, 0.7f, 0.4f));
  VolumeActor head = headActor(true);
  head.selectRegion = Aabb{vec3(-1.0f), vec3(0.004f, 1.0f, 1.0f)};  // volume space: x > 4 mm cut away
  head.stillViewBuffer = true;  // the static modality's pixels are kept while the camera stays
  const Entity h = named(r, "head");
  place(r, h, vec3(0.0f), vec3(1.0f));
  r.emplace<VolumeActor>(h, std::move(head));
  auto lesion = makeLesionSeries(64, 20, 0.05f);
  NIMBUS_CHECK_MSG(lesion.ok(), lesion.error().format());
  VolumeActor a;
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{0.0, vec3(0.2f, 0.05f, 0.0f)}, {100.0, vec3(0.95f, 0.45f, 0.1f)}, {255.0, vec3(1.0f, 0.95f, 0.4f)}},
      {{0.0, 0.0}, {30.0, 0.0}, {60.0, 0.15}, {160.0, 0.35}, {255.0, 0.9}}));
  a.selectValues = std::make_pair(30.0f, 255.0f);
  a.shading = true;
  a.shadingGradient = ShadingGradient::LiveCentral;  // no gradient volume per frame
  NIMBUS_CHECK(playSeries(a, *lesion, 2.0, false));
  const Entity l = named(r, "lesion");
  place(r, l, vec3(0.022f, 0.03f, 0.008f), vec3(1.0f), glm::angleAxis(glm::radians(28.0f), glm::normalize(vec3(0.3f, 1.0f, 0.2f))));
  r.emplace<VolumeActor>(l, std::move(a));
  stillCamera(r, vec3(0.32f, 0.1f, 0.1f), vec3(0.01f, 0.015f, 0.0f));
  return r;
}

// Paper 003's Multiball: Fireball (100^3, 10 frames) and Movingball (128^3,
// 50 frames) as two modalities of different resolutions, the ball's grid
// turned 30 degrees and smaller, overlapping; a still camera.
Registry makeMultiballScene() {
  Registry r;
  volumeLights(r, vec3(0.5f, 0.8f, 0.6f));
  const Entity fire = named(r, "fireball");
  place(r, fire, vec3(0.0f), vec3(1.0f));
  r.emplace<VolumeActor>(fire, phantomSeriesActor(makeFireballSeries(100, 10), 1.0));
  const Entity ball = named(r, "movingball");
  place(r, ball, vec3(0.0f, 0.02f, 0.03f), vec3(0.6f), glm::angleAxis(glm::radians(30.0f), vec3(0.0f, 0.0f, 1.0f)));
  r.emplace<VolumeActor>(ball, phantomSeriesActor(makeMovingballSeries(128, 50), 5.0));
  stillCamera(r, vec3(0.05f, 0.12f, 0.45f), vec3(0.0f));
  return r;
}

Registry makeDefaultScene() {
  Registry r;
  GroundParams ground;
  ground.sizeMetres = 1600.0f;
  ground.cells = 400;
  auto h = [&](float x, float z) { return groundHeight(ground, x, z); };

  {
    const Entity e = named(r, "sun");
    Sun sun;
    const float el = glm::radians(32.0f), az = glm::radians(215.0f);
    sun.direction = vec3(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
    sun.color = vec3(1.0f, 0.93f, 0.82f);
    sun.intensity = 4.0f;
    r.emplace<Sun>(e, sun);
    Sky sky;
    sky.intensity = 0.8f;
    r.emplace<Sky>(named(r, "sky"), sky);
  }
  {
    const Entity e = named(r, "ground");
    r.emplace<Mesh>(e, Mesh{makeGroundMesh(ground)});
  }
  {
    // Cesium's textured box, compiled into the binary (content/assets/LICENSES.md).
    Result<std::shared_ptr<MeshAsset>> box =
        loadGltfFromMemory(std::string(embedded::kBoxTexturedGltf), "BoxTextured.gltf (built in)");
    NIMBUS_CHECK_MSG(box.ok(), box.error().format());
    const Entity e = named(r, "cesium box");
    place(r, e, vec3(6.0f, h(6.0f, -4.0f) + 2.5f, -4.0f), vec3(5.0f),
          glm::angleAxis(glm::radians(30.0f), vec3(0, 1, 0)));
    r.emplace<Mesh>(e, Mesh{*box});
  }
  struct Ball {
    vec3 xz;  // x, radius, z
    vec3 color;
  };
  const Ball balls[] = {{{-8.0f, 3.0f, 2.0f}, {0.75f, 0.18f, 0.12f}},
                        {{-2.0f, 1.6f, 9.0f}, {0.85f, 0.75f, 0.25f}},
                        {{14.0f, 2.2f, 6.0f}, {0.15f, 0.35f, 0.75f}}};
  for (const Ball& b : balls) {
    const Entity e = named(r, "sphere");
    place(r, e, vec3(b.xz.x, h(b.xz.x, b.xz.z) + b.xz.y * 0.9f, b.xz.z), vec3(2.0f * b.xz.y));
    r.emplace<Mesh>(e, Mesh{makeSphereMesh(vec4(b.color, 1.0f), 64)});
  }
  for (int i = 0; i < 5; ++i) {
    const float a = glm::radians(40.0f + 28.0f * float(i));
    const vec3 p(28.0f * std::cos(a), 0.0f, -28.0f * std::sin(a));
    const float height = 6.0f + 3.0f * float(i % 3);
    const Entity e = named(r, "column");
    place(r, e, vec3(p.x, h(p.x, p.z) + 0.5f * height - 0.5f, p.z), vec3(1.6f, height, 1.6f));
    r.emplace<Mesh>(e, Mesh{makeBoxMesh(vec4(0.78f, 0.74f, 0.68f, 1.0f))});
  }
  {
    // Ground fog in the valley: a homogeneous box, lit by an emission that
    // stands for scattered sky light (a thick layer shows emission / sigmaT).
    const Entity e = named(r, "valley fog");
    place(r, e, vec3(-6.0f, h(-6.0f, 0.0f) - 1.0f, 0.0f), vec3(70.0f, 8.0f, 150.0f));
    HomogeneousMedium fog;
    fog.sigmaT = 0.014f;
    fog.emission = fog.sigmaT * vec3(0.55f, 0.6f, 0.68f);
    r.emplace<HomogeneousMedium>(e, fog);
  }
  {
    // A volume actor in the level: the MRI head as a 2 m monument.
    const Entity e = named(r, "mri head");
    // 25x: a 4.5 m monument, facing the middle of the scene.
    place(r, e, vec3(-16.0f, h(-16.0f, -9.0f) + 1.8f, -9.0f), vec3(25.0f),
          glm::angleAxis(glm::radians(-120.0f), vec3(0, 1, 0)) * rasToWorld());
    r.emplace<VolumeActor>(e, headActor(true));
  }
  {
    // Cumulus over the valley (paper 004): a 3.2 x 0.4 km field, its base about 220 m up.
    ProceduralCloudParams p;
    p.dims = glm::ivec3(129, 17, 129);
    p.cellSize = 25.0f;
    p.seed = 11;
    p.coverage = 0.5f;
    Result<std::shared_ptr<CloudField>> field = makeCumulusField(p);
    NIMBUS_CHECK_MSG(field.ok(), field.error().format());
    const Entity e = named(r, "cumulus");
    place(r, e, vec3(0.0f, 420.0f, -600.0f), vec3(1.0f));
    Cloud cloud;
    cloud.field = *field;
    r.emplace<Cloud>(e, std::move(cloud));
  }
  // The mountains around the valley: a 2049^2 C-LOD terrain (10 m
  // samples, 20.5 km across, the paper's size), flattened under the level
  // (the rolling ground sits on it), with ground fog in its low valleys.
  vec3 valley(0.0f);  // world position of a fog-filled valley floor for the camera path
  float fogTop = 0.0f;
  {
    ProceduralTerrainParams p;
    p.size = 2049;
    p.spacing = 10.0f;
    p.height = 1500.0f;
    p.seed = 7;
    // Generated once per process (tests and tools build the default scene often).
    static const std::shared_ptr<HeightField> raw = *makeProceduralTerrain(p);
    const int n = raw->size();
    const float half = 0.5f * raw->extent().x;  // square: p.spacing on both axes
    std::vector<float> sorted = raw->heights();
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const float plateau = sorted[sorted.size() / 2];
    std::vector<float> heights(raw->heights().size());
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const float x = float(i) * p.spacing - half, z = float(j) * p.spacing - half;
        const float m = glm::smoothstep(1100.0f, 3000.0f, std::sqrt(x * x + z * z));
        heights[size_t(j) * n + i] = glm::mix(plateau, raw->at(i, j), m);
      }
    auto field = std::make_shared<HeightField>(n, p.spacing, std::move(heights), raw->source() + ", flattened in the middle");
    // Local heights are lifted so that the plateau sits 3 m under the level's ground.
    const vec3 position(0.0f, -3.0f - plateau, 0.0f);
    // The lowest sample 3.5 to 6 km north of the level: the valley the camera descends into.
    float lowest = INFINITY;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const float x = float(i) * p.spacing - half, z = float(j) * p.spacing - half;
        if (z < -6000.0f || z > -3500.0f || std::abs(x) > 2500.0f || field->at(i, j) >= lowest) continue;
        lowest = field->at(i, j);
        valley = vec3(x, lowest + position.y, z);
      }
    fogTop = std::min(plateau - 30.0f, lowest + 90.0f);
    const Entity e = named(r, "mountains");
    place(r, e, position, vec3(1.0f));
    Terrain t;
    t.field = field;
    r.emplace<Terrain>(e, std::move(t));
    GroundFog fog;
    fog.valleyLevel = fogTop;
    fog.extinction = 0.012f;
    r.emplace<GroundFog>(e, fog);
    fogTop += position.y;
  }
  {
    const Entity e = named(r, "camera");
    Camera cam;
    cam.verticalFovDegrees = 50.0f;
    cam.nearPlane = 0.1f;
    cam.farPlane = 30000.0f;
    r.emplace<Camera>(e, cam);
    // Orbit from high above, sweeping round and down into the fog layer.
    std::vector<CameraKeyframe> keys;
    const vec3 target(0.0f, h(0.0f, 0.0f) + 2.0f, 0.0f);
    for (int i = 0; i <= 6; ++i) {
      const float u = float(i) / 6.0f;
      const float a = glm::radians(-60.0f + 150.0f * u);
      const float radius = 62.0f - 30.0f * u;
      const float x = radius * std::sin(a), z = radius * std::cos(a);
      const float y = h(x, z) + 24.0f - 21.0f * u;
      keys.push_back(CameraKeyframe{2.0 * i, vec3(x, y, z), std::nullopt, target + vec3(0.0f, -2.0f * u, 0.0f)});
    }
    // Then out of the level: up through the clouds, over the mountains,
    // down into the fog of a valley and along it.
    const vec3 ahead = glm::normalize(vec3(valley.x, 0.0f, valley.z));
    keys.push_back(CameraKeyframe{15.0, vec3(10.0f, 60.0f, -200.0f), std::nullopt, vec3(0.0f, 300.0f, -1500.0f)});
    keys.push_back(CameraKeyframe{19.0, vec3(100.0f, 450.0f, -1500.0f), std::nullopt, vec3(valley.x, 600.0f, valley.z)});
    keys.push_back(CameraKeyframe{23.0, valley + vec3(0.0f, 700.0f, 1800.0f), std::nullopt, valley});
    keys.push_back(CameraKeyframe{27.0, vec3(valley.x, fogTop + 15.0f, valley.z + 500.0f), std::nullopt,
                                  valley + vec3(0.0f, 40.0f, 0.0f) - 300.0f * ahead * 0.0f});
    keys.push_back(CameraKeyframe{30.0, vec3(valley.x, fogTop - 30.0f, valley.z - 200.0f), std::nullopt,
                                  vec3(valley.x, fogTop - 40.0f, valley.z - 2000.0f)});
    Result<CameraPathCurve> curve = CameraPathCurve::create(std::move(keys), "default scene");
    NIMBUS_CHECK_MSG(curve.ok(), curve.error().format());
    // The keys are placed by eye; the mountains between them are not. The
    // orbit of the level (to 12 s) flies low over the rolling ground, which
    // covers the terrain's plateau; the flight after it keeps its clearance.
    r.emplace<CameraPath>(
        e, CameraPath{std::make_shared<CameraPathCurve>(clampPathAboveTerrain(r, *curve, kPathClearance, 12.0))});
    const CameraPose start = r.get<CameraPath>(e).curve->evaluate(0.0);
    r.emplace<Transform>(e, Transform{start.position, start.rotation, vec3(1.0f)});
  }
  return r;
}

std::vector<BuiltinSceneInfo> builtinScenes() {
  std::vector<BuiltinSceneInfo> out = {
      {"default", "rolling ground, glTF and primitive meshes, sun and sky, a fog box, an MRI head, cumulus clouds, 2049^2 C-LOD mountains with valley fog, a 30 s camera path"},
      {"volume-head", "the MRI head of mricron-data (or a phantom), shaded DVR, an 8 s orbit"},
      {"live-edit", "live-edited volumes (paper 002): the temporal-bone phantom and the MRI head drilled by scripted erosion paths over 8 s, shaded on the fly"},
      {"volume-head-cutaway", "the MRI head cut along the mid-sagittal plane (mri-anatomy preset: skin, skull and brain on the cut face), an 8 s swing over the cut"},
      {"time-varying", "time-varying volumes (paper 003): Fireball (100^3, 10 frames at 2 a second) and Movingball (128^3, 50 frames at 5 a second), looped, under a slowly swinging camera"},
      {"multimodal", "paper 003's multimodal case on real data: the MRI head of mricron-data (static, its right half deselected) and a growing lesion series on its own turned grid (10 s), a still camera"},
      {"multiball", "paper 003's Multiball: Fireball and a turned, smaller Movingball as two overlapping modalities (10 s), a still camera"},
      {"vtk-composite", "the peer's workload (VTK's CPU ray caster on Colin27): grey ramp, opacity 0 to 0.6 over 76-178, step 0.5 voxel, exact pre-integration, VTK's early termination (255/32767), a 30 degree view from 500 mm orbiting 2 degrees a second"},
      {"vtk-shaded", "vtk-composite shaded (a precomputed gradient volume, lit by a sun)"},
      {"vtk-mip", "vtk-composite as a maximum intensity projection"}};
  out.push_back({"clouds", "a 257x33x257 procedural cumulus field, 10 x 1.3 km, and a 20 s flight into, through and above it"});
  out.push_back({"terrain", "paper 004's terrain: 2049^2 procedural mountains (20.5 km) with valley fog, and a 20 s flight over them and into the fog"});
  out.push_back({"clouds-paper", "paper 004's configuration: a 513x65x513 cumulus field (20 m cells) and the same 20 s flight"});
  for (const MediaTestCase c : allMediaTestCases()) out.push_back({mediaTestCaseName(c), mediaTestCaseDescription(c)});
  for (const CloudTestCase c : allCloudTestCases())
    out.push_back({cloudTestCaseName(c), "cloud test scene: a 65x17x65 cumulus, " + cloudTestCaseName(c).substr(6)});
  return out;
}

Result<Registry> makeBuiltinScene(const std::string& name) {
  if (name == "default") return makeDefaultScene();
  if (name == "volume-head") return makeVolumeHeadScene();
  if (name == "volume-head-cutaway") return makeVolumeHeadScene(true);
  if (name == "live-edit") return makeLiveEditScene();
  if (name == "time-varying") return makeTimeVaryingScene();
  if (name == "multimodal") return makeMultimodalScene();
  if (name == "multiball") return makeMultiballScene();
  if (name == "vtk-composite") return makeVtkPeerScene(VolumeRenderMode::Dvr, false);
  if (name == "vtk-shaded") return makeVtkPeerScene(VolumeRenderMode::Dvr, true);
  if (name == "vtk-mip") return makeVtkPeerScene(VolumeRenderMode::Mip, false);
  if (name == "clouds") return makeCloudFlythroughScene({257, 33, 257}).registry;
  if (name == "terrain") return makeTerrainFlythroughScene().registry;
  if (name == "clouds-paper") return makeCloudFlythroughScene({513, 65, 513}).registry;
  for (const MediaTestCase c : allMediaTestCases())
    if (name == mediaTestCaseName(c)) return makeMediaTestScene(c).registry;
  for (const CloudTestCase c : allCloudTestCases())
    if (name == cloudTestCaseName(c)) return makeCloudTestScene(c).registry;
  std::string list;
  for (const BuiltinSceneInfo& s : builtinScenes()) list += (list.empty() ? "" : ", ") + s.name;
  return Error("", "", "unknown built-in scene '" + name + "' (known: " + list + ")");
}

std::vector<BuiltinPathInfo> builtinPaths() {
  return {
      {"terrain-flyover", "terrain", "over the 2049^2 mountains (the first 55 % of the terrain flight)", 0.0, 0.55},
      {"fog-descent", "terrain", "down into the valley fog and along it (the rest of the terrain flight)", 0.55, 1.0},
      {"cloud-pass", "clouds", "into, through and out of a cumulus (the middle half of the cloud flight)", 0.25, 0.75},
      {"volume-orbit", "volume-head", "an orbit of the MRI head", 0.0, 1.0},
      {"vtk-orbit", "vtk-composite", "the peer's 42 degree orbit (22 frames: 2 degrees a frame)", 0.0, 1.0,
       {"vtk-shaded", "vtk-mip"}},
      {"default", "default", "the default scene's whole path", 0.0, 1.0},
  };
}

bool BuiltinPathInfo::belongsTo(const std::string& sceneName) const {
  return sceneName == scene || std::find(alsoIn.begin(), alsoIn.end(), sceneName) != alsoIn.end();
}

const BuiltinPathInfo* findBuiltinPath(const std::string& name) {
  static const std::vector<BuiltinPathInfo> paths = builtinPaths();
  for (const BuiltinPathInfo& p : paths)
    if (p.name == name) return &p;
  return nullptr;
}

Result<CameraPathCurve> makeBuiltinPath(const std::string& name, const CameraPathCurve& scenePath) {
  const BuiltinPathInfo* info = findBuiltinPath(name);
  if (!info) {
    std::string names;
    for (const BuiltinPathInfo& p : builtinPaths()) names += (names.empty() ? "" : ", ") + p.name;
    return Error("builtin:" + name, "", "no such built-in path (there are: " + names + ")");
  }
  const double t0 = scenePath.startTime() + info->from * scenePath.duration();
  const double t1 = scenePath.startTime() + info->to * scenePath.duration();
  // Sampled every quarter second with explicit rotations: the same motion, re-timed from 0.
  const int steps = std::max(2, int(std::ceil((t1 - t0) / 0.25)));
  std::vector<CameraKeyframe> keys;
  for (int i = 0; i <= steps; ++i) {
    const double t = t0 + (t1 - t0) * double(i) / double(steps);
    const CameraPose pose = scenePath.evaluate(t);
    keys.push_back(CameraKeyframe{t - t0, pose.position, pose.rotation, std::nullopt});
  }
  return CameraPathCurve::create(std::move(keys), "builtin:" + name);
}

}  // namespace nimbus
