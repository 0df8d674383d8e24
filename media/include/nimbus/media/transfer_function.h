// One-dimensional transfer functions: colour and opacity as piecewise-linear
// functions of the data value (separate control-point lists, as ParaView and
// VTK keep them).
//
// Opacity points give alpha in [0, 1]: the opacity of a slab one "unit
// distance" thick. The extinction is tau(s) = -ln(1 - alpha) per unit
// distance, and between opacity points tau (not alpha) is linear in s, so
// integrals of tau are exact in closed form. Alpha is clamped to 1 - 1e-6
// (tau <= 13.8): fully opaque to the eye, finite for the arithmetic. Colours
// are non-associated linear RGB (the emission of the medium is tau * color,
// so an optically thick region shows `color`).
//
// Outside the first and last points the end values hold.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "nimbus/engine/json_reader.h"
#include "nimbus/engine/math.h"
#include "nimbus/engine/result.h"

namespace nimbus {

struct ColorPoint {
  double value = 0.0;
  vec3 color{1.0f};
};

struct OpacityPoint {
  double value = 0.0;
  double alpha = 0.0;
};

class TransferFunction {
 public:
  static constexpr double kMaxAlpha = 1.0 - 1e-6;

  TransferFunction() = default;
  // Points are sorted by value; equal values make a step. Needs at least one
  // point of each kind.
  static Result<TransferFunction> create(std::vector<ColorPoint> colors, std::vector<OpacityPoint> opacities,
                                         std::string name = "");

  double extinction(double s) const;  // tau per unit distance
  double alpha(double s) const;       // 1 - exp(-tau), opacity of a unit slab
  vec3 color(double s) const;

  // Exact integrals over [a, b] (a <= b): of tau, and of tau * color per channel.
  double integrateExtinction(double a, double b) const;
  dvec3 integrateEmission(double a, double b) const;
  // Largest tau over [a, b], for empty-space skipping (0 means nothing there).
  double maxExtinction(double a, double b) const;
  // Largest colour component over all points (for clamping associated colour).
  vec3 maxColor() const;

  // The range the points cover.
  double minValue() const;
  double maxValue() const;

  const std::vector<ColorPoint>& colorPoints() const { return colors_; }
  const std::vector<OpacityPoint>& opacityPoints() const { return opacities_; }
  const std::string& name() const { return name_; }
  // Identifies the content (points), for sharing derived tables.
  uint64_t hash() const { return hash_; }

  // Scale every opacity point's value range linearly from [a0, a1] to [b0, b1]
  // (presets are written for normalised data and rescaled to a volume's range).
  TransferFunction rescaled(double a0, double a1, double b0, double b1) const;
  // Zero opacity outside [lo, hi] (steps just outside lo and hi), the same
  // inside, lo and hi included: paper 003's selection of a value range
  // (only selected samples are composited). Colours are unchanged.
  TransferFunction windowed(double lo, double hi) const;

 private:
  std::vector<ColorPoint> colors_;
  std::vector<OpacityPoint> opacities_;
  std::vector<double> tau_;  // per opacity point
  std::string name_;
  uint64_t hash_ = 0;
};

// Presets written for data normalised to [0, 1]: "ct-bone", "ct-soft-tissue",
// "mri-brain", "mri-head", "mri-anatomy" (for cut-aways), "cloud", "grey-ramp".
std::vector<std::string> transferFunctionPresetNames();
Result<TransferFunction> transferFunctionPreset(const std::string& name);

// JSON: {"colors": [[value, r, g, b], ...], "opacities": [[value, alpha], ...]}
// or {"preset": "ct-bone", "range": [lo, hi]} (a preset mapped onto [lo, hi]).
std::optional<TransferFunction> readTransferFunction(JsonObjectReader& object);
Result<TransferFunction> loadTransferFunction(const std::filesystem::path& file);
std::string transferFunctionToJson(const TransferFunction& tf);

}  // namespace nimbus
