#include "nimbus/content/knobs.h"

#include <cstdio>

#include "nimbus/engine/components.h"
#include "nimbus/engine/json_reader.h"
#include "nimbus/terrain/terrain.h"
#include "nimbus/clouds/cloud.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/volume_actor.h"

namespace nimbus {

namespace {

std::string number(double v, const char* unit = "") {
  char s[48];
  std::snprintf(s, sizeof s, "%g%s", v, unit);
  return s;
}

template <class C, class F>
void each(Registry& r, F&& f) {
  r.view<C>().each([&](Entity, C& c) { f(c); });
}

// A ProjectionResolution knob's value (its divisor) by its scene-file name.
std::string resolutionLabel(double v) { return choiceName(ProjectionResolution(int(v)), projectionResolutionNames()); }

template <class C>
bool has(const Registry& r) {
  return !r.view<C>().empty();
}

}  // namespace

std::vector<Knob> sceneKnobs(const Registry& scene) {
  std::vector<Knob> k;
  if (has<Terrain>(scene)) {
    k.push_back({"terrain.pixelError", "terrain screen-space error (pixels)", {8, 4, 2, 1, 0.5}, 2,
                 [](double v) { return number(v, " px"); },
                 [](Registry& r, RenderConfig&, double v) { each<Terrain>(r, [&](Terrain& t) { t.pixelError = float(v); }); }});
    k.push_back({"terrain.shadows", "terrain self-shadows: horizon map / shadow rays", {1, 0}, 1, [](double v) { return v ? "horizon" : "rays"; },
                 [](Registry& r, RenderConfig&, double v) {
                   each<Terrain>(r, [&](Terrain& t) { t.shadows = v ? TerrainShadows::Horizon : TerrainShadows::Rays; });
                 }});
    k.push_back({"terrain.morphing", "terrain geomorphing", {0, 1}, 1, [](double v) { return v ? "on" : "off"; },
                 [](Registry& r, RenderConfig&, double v) { each<Terrain>(r, [&](Terrain& t) { t.lod.morphing = v != 0; }); }});
  }
  if (has<GroundFog>(scene)) {
    k.push_back({"fog.render", "fog: sort-free emissive model / sorted pre-integrated projection / exact ray crossing",
                 {1, 0, 2}, 0, [](double v) { return v == 1 ? "emissive" : v == 2 ? "exact" : "projected"; },
                 [](Registry& r, RenderConfig&, double v) {
                   each<GroundFog>(r, [&](GroundFog& f) {
                     f.render = v == 1 ? FogRender::Emissive : v == 2 ? FogRender::Exact : FogRender::Projected;
                   });
                 }});
    k.push_back({"fog.tableLengths", "fog pre-integration table: length steps", {16, 32, 64, 128, 256}, 64,
                 [](double v) { return number(v); },
                 [](Registry& r, RenderConfig&, double v) { each<GroundFog>(r, [&](GroundFog& f) { f.tableLengths = int(v); }); }});
    k.push_back({"fog.resolution", "fog rasterised at a quarter / half / all of the image's resolution per axis (upsampled by depth)",
                 {4, 2, 1}, 4, resolutionLabel,
                 [](Registry& r, RenderConfig&, double v) {
                   each<GroundFog>(r, [&](GroundFog& f) { f.resolution = ProjectionResolution(int(v)); });
                 }});
  }
  if (has<Cloud>(scene)) {
    k.push_back({"cloud.accuracy", "cloud C-LOD accuracy c", {10, 30, 100, 300}, 100, [](double v) { return number(v); },
                 [](Registry& r, RenderConfig&, double v) { each<Cloud>(r, [&](Cloud& c) { c.lod.accuracy = float(v); }); }});
    k.push_back({"cloud.minimumAccuracy", "cloud C-LOD minimum accuracy C", {2, 4, 8}, 2, [](double v) { return number(v); },
                 [](Registry& r, RenderConfig&, double v) { each<Cloud>(r, [&](Cloud& c) { c.lod.minimumAccuracy = float(v); }); }});
    k.push_back({"cloud.morphing", "cloud volumetric morphing", {0, 1}, 1, [](double v) { return v ? "on" : "off"; },
                 [](Registry& r, RenderConfig&, double v) { each<Cloud>(r, [&](Cloud& c) { c.lod.morphing = v != 0; }); }});
    k.push_back({"cloud.render", "cloud: projected tetrahedra / exact ray-tetrahedron integration", {0, 1}, 0,
                 [](double v) { return v ? "ray" : "projected"; },
                 [](Registry& r, RenderConfig&, double v) {
                   each<Cloud>(r, [&](Cloud& c) { c.render = v ? CloudRenderMode::RayCast : CloudRenderMode::Projected; });
                 }});
    k.push_back({"cloud.tableValues", "cloud pre-integration table: light values", {16, 32, 64, 128}, 64,
                 [](double v) { return number(v); },
                 [](Registry& r, RenderConfig&, double v) { each<Cloud>(r, [&](Cloud& c) { c.tableValues = int(v); }); }});
    k.push_back({"cloud.resolution", "clouds rasterised at a quarter / half / all of the image's resolution per axis (upsampled by depth)",
                 {4, 2, 1}, 2, resolutionLabel,
                 [](Registry& r, RenderConfig&, double v) {
                   each<Cloud>(r, [&](Cloud& c) { c.resolution = ProjectionResolution(int(v)); });
                 }});
  }
  if (has<VolumeActor>(scene)) {
    k.push_back({"volume.step", "volume actor ray step (voxels)", {4, 2, 1, 0.5}, 1, [](double v) { return number(v, " voxel"); },
                 [](Registry& r, RenderConfig&, double v) { each<VolumeActor>(r, [&](VolumeActor& a) { a.stepVoxels = float(v); }); }});
    k.push_back({"volume.classification", "volume actor: fast table / post-classified / exact table", {1, 2, 0}, 0,
                 [](double v) { return v == 1 ? "fast table" : v == 2 ? "post-classified" : "exact table"; },
                 [](Registry& r, RenderConfig&, double v) {
                   each<VolumeActor>(r, [&](VolumeActor& a) {
                     a.classification = v == 1 ? Classification::PreintegratedFast
                                        : v == 2 ? Classification::PostClassified
                                                 : Classification::PreintegratedExact;
                   });
                 }});
    k.push_back({"volume.tableResolution", "volume actor pre-integration table nodes", {32, 64, 128, 256}, 256,
                 [](double v) { return number(v); },
                 [](Registry& r, RenderConfig&, double v) { each<VolumeActor>(r, [&](VolumeActor& a) { a.tableResolution = int(v); }); }});
    k.push_back({"volume.gradientPrecision", "volume actor gradient volume (central differences): 16-bit components / floats",
                 {16, 32}, 16, [](double v) { return v == 16 ? "16-bit" : "float"; },
                 [](Registry& r, RenderConfig&, double v) { each<VolumeActor>(r, [&](VolumeActor& a) { a.packedGradients = v == 16; }); }});
    k.push_back({"volume.gradient", "volume actor gradient estimator", {0, 1, 2}, 0,
                 [](double v) { return v == 1 ? "regression 3^3" : v == 2 ? "regression 5^3" : "central differences"; },
                 [](Registry& r, RenderConfig&, double v) {
                   each<VolumeActor>(r, [&](VolumeActor& a) {
                     a.gradient = v == 1 ? GradientEstimator::Regression3
                                  : v == 2 ? GradientEstimator::Regression5
                                           : GradientEstimator::CentralDifferences;
                   });
                 }});
  }
  // Sun shadows of media: only where the sun can be shadowed by a medium.
  if (has<Sun>(scene) && (has<Cloud>(scene) || has<GroundFog>(scene) || has<VolumeActor>(scene) ||
                          has<HomogeneousMedium>(scene))) {
    k.push_back({"shadows.media", "sun shadows cast by media: off / sun-space map / exact per shadow ray", {0, 1, 2}, 1,
                 [](double v) { return v == 0 ? "off" : v == 1 ? "coarse" : "exact"; },
                 [](Registry&, RenderConfig& c, double v) {
                   c.settings.mediaShadows = v == 0 ? MediaShadows::Off : v == 1 ? MediaShadows::Coarse : MediaShadows::Exact;
                 }});
    k.push_back({"shadows.mapResolution", "media shadow map texels per side (coarse)", {32, 64, 128, 256}, 128,
                 [](double v) { return number(v); },
                 [](Registry&, RenderConfig& c, double v) { c.settings.shadowMapResolution = int(v); }});
  }
  // Sunlight inside fog and clouds: only where something can shadow them.
  if (has<Sun>(scene) && (has<Cloud>(scene) || has<GroundFog>(scene)) &&
      (has<Terrain>(scene) || has<Mesh>(scene) || has<Cloud>(scene) + has<GroundFog>(scene) + has<VolumeActor>(scene) +
                                                          has<HomogeneousMedium>(scene) >= 2)) {
    k.push_back({"shadows.lightShafts",
                 "sunlight in fog and clouds past surfaces and other media: off / maps at vertices / maps along rays / exact",
                 {0, 1, 2, 3}, 1, [](double v) { return v == 0 ? "off" : v == 1 ? "coarse" : v == 2 ? "fine" : "exact"; },
                 [](Registry&, RenderConfig& c, double v) {
                   c.settings.lightShafts = v == 0   ? LightShafts::Off
                                            : v == 1 ? LightShafts::Coarse
                                            : v == 2 ? LightShafts::Fine
                                                     : LightShafts::Exact;
                 }});
    k.push_back({"shadows.lightShaftMap", "surfaces' sun-space depth map texels per side (coarse light shafts)",
                 {128, 256, 512, 1024}, 256, [](double v) { return number(v); },
                 [](Registry&, RenderConfig& c, double v) { c.settings.lightShaftMapResolution = int(v); }});
  }
  k.push_back({"resolutionScale", "image resolution scale (rendered small, resampled)", {0.5, 0.75, 1}, 1,
               [](double v) { return number(v, "x"); },
               [](Registry&, RenderConfig& c, double v) { c.resolutionScale = float(v); }});
  k.push_back({"samplesPerPixel", "anti-aliasing: primary rays per pixel (stratified, averaged; the reference takes 16)",
               {1, 4, 9}, 1, [](double v) { return number(v, " spp"); },
               [](Registry&, RenderConfig& c, double v) { c.settings.samplesPerPixel = int(v); }});
  return k;
}

void applyReference(Registry& r, RenderConfig& c) {
  each<Terrain>(r, [](Terrain& t) {
    t.pixelError = 0.1f;
    t.shadows = TerrainShadows::Rays;
  });
  each<GroundFog>(r, [](GroundFog& f) {
    f.render = FogRender::Exact;
    f.tableValues = 128;
    f.tableLengths = 1024;
    f.terminationTransmittance = 0.0f;
    f.resolution = ProjectionResolution::Full;
  });
  each<Cloud>(r, [](Cloud& cl) {
    cl.render = CloudRenderMode::Reference;
    cl.tableValues = 128;
    cl.tableLengths = 256;
    cl.terminationTransmittance = 0.0f;
    cl.resolution = ProjectionResolution::Full;
  });
  each<VolumeActor>(r, [](VolumeActor& a) { a.packedGradients = false; });
  r.context<VolumeRenderOptions>().reference = true;
  c.settings.mediaShadows = MediaShadows::Exact;
  c.settings.lightShafts = LightShafts::Exact;
  c.settings.samplesPerPixel = kReferenceSamplesPerPixel;
  c.resolutionScale = 1.0f;
}

std::string referenceDescription() {
  return "terrain refined to 0.1 px, its shadows by rays; fog by exact ray crossing of its tetrahedra, 128 x 128 x 1024 table; clouds on the "
         "full-resolution lattice with exact ray integration, 128 x 128 x 256 table; volume actors brute force "
         "(fine steps, double precision, float gradients); media shadows exact per shadow ray; sunlight in media by exact rays (the fog's every half terrain sample along "
         "each ray); full image size, 16 stratified samples per pixel";
}

}  // namespace nimbus
