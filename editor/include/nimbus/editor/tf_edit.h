// The transfer-function editor's model, without any UI: the control points a
// user adds, drags and deletes, colour stops, window/level of the whole
// function, the display scale of the opacity axis, and the data histogram
// drawn behind it. The ImGui panel (viewer.cpp) and the editor's script mode
// call the same operations, so tests drive exactly what a user does.
//
// Every edit is checked: an edit that would leave no valid transfer
// function (deleting the last two opacity points, a zero-width or inverted
// range, a value outside the finite floats) is refused with a message and
// leaves the model as it was.
#pragma once

#include <string>
#include <vector>

#include "nimbus/engine/result.h"
#include "nimbus/media/transfer_function.h"

namespace nimbus {

class VolumeGrid;

// Counts of a volume's values in `bins` equal bins over [lo, hi] (values
// outside go to the end bins). Computed once per volume (grid identity and
// version) by the editor's render thread.
struct Histogram {
  double lo = 0.0, hi = 1.0;
  std::vector<uint64_t> counts;
  uint64_t peak() const;
  // Bar height in [0, 1] for bin i: linear, or log(1 + n) / log(1 + peak).
  float height(size_t i, bool logScale) const;
};
Histogram computeHistogram(const VolumeGrid& grid, int bins, double lo, double hi);
Histogram computeHistogram(const std::vector<float>& values, int bins, double lo, double hi);

// How the opacity axis is drawn: alpha itself, or alpha^(1/gamma) so that
// the bottom of the axis (nearly transparent, where volume rendering's
// detail lives) gets most of the height.
struct OpacityScale {
  bool power = false;
  float gamma = 3.0f;
  float toScreen(double alpha) const;   // [0, 1] -> [0, 1]
  double fromScreen(float y) const;     // inverse
};

class TfEditModel {
 public:
  TfEditModel() = default;
  // The points of `tf`, with [dataLo, dataHi] as the data's range (the
  // histogram's; the robust range of the volume).
  TfEditModel(const TransferFunction& tf, double dataLo, double dataHi);

  const std::vector<OpacityPoint>& opacity() const { return opacity_; }
  const std::vector<ColorPoint>& colors() const { return colors_; }
  double dataLo() const { return dataLo_; }
  double dataHi() const { return dataHi_; }

  // Opacity points (kept sorted by value; indices are after sorting).
  Status addOpacityPoint(double value, double alpha);
  // Moves point i; it may not pass its neighbours (its value is clamped
  // between them), alpha is clamped to [0, 1].
  Status moveOpacityPoint(size_t i, double value, double alpha);
  Status removeOpacityPoint(size_t i);  // refused below two points
  // Colour stops.
  Status addColorStop(double value, const vec3& color);
  Status setColor(size_t i, const vec3& color);
  Status moveColorStop(size_t i, double value);
  Status removeColorStop(size_t i);     // refused below one stop
  // Window/level of the whole function: every point's value is mapped so
  // that [lo, hi] of the points becomes [lo + shift, lo + shift + (hi - lo) * scale].
  Status windowLevel(double shift, double scale);
  // Maps the points from their current extent onto [lo, hi] (refused when
  // hi <= lo or either is not finite).
  Status setRange(double lo, double hi);
  // The extent of the points (first to last of either kind).
  double pointsLo() const;
  double pointsHi() const;

  // The transfer function these points make.
  Result<TransferFunction> build(const std::string& name = "edited") const;
  // Index of the opacity point nearest (value, alpha) within the given
  // distances, or -1.
  int nearestOpacityPoint(double value, double alpha, double valueRadius, double alphaRadius,
                          const OpacityScale& scale) const;

 private:
  static Status finite(double v, const char* what);
  std::vector<OpacityPoint> opacity_;
  std::vector<ColorPoint> colors_;
  double dataLo_ = 0.0, dataHi_ = 1.0;
};

}  // namespace nimbus
