// The accuracy knobs of every effect, in one place: what `nimbus accuracy`
// sweeps and what `nimbus render --max-error` sets. Each knob exists only
// when the scene holds its effect (simulate only what the scene calls for).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/renderer.h"

namespace nimbus {

// What a knob may change besides components: renderer settings and the
// image scale (render at scale x size, resampled to the size).
struct RenderConfig {
  RenderSettings settings;
  float resolutionScale = 1.0f;
};

struct Knob {
  std::string name;         // e.g. "terrain.pixelError"
  std::string description;
  std::vector<double> values;  // swept, from cheap to fine where that is meaningful
  double defaultValue = 0.0;
  std::function<std::string(double)> label;  // value -> text ("2 px", "emissive")
  std::function<void(Registry&, RenderConfig&, double)> apply;
};

// The knobs of the effects `scene` holds, each at its default value listed.
std::vector<Knob> sceneKnobs(const Registry& scene);

// The reference renderer's settings: full-resolution clouds (no LOD, exact
// ray integration), terrain refined to 0.1 px, fine pre-integration tables,
// brute-force volume actors, full image size.
void applyReference(Registry& scene, RenderConfig& config);
// The reference's anti-aliasing: finer than the samplesPerPixel knob's values.
inline constexpr int kReferenceSamplesPerPixel = 16;
std::string referenceDescription();

}  // namespace nimbus
