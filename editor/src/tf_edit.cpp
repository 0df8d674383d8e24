#include "nimbus/editor/tf_edit.h"

#include <algorithm>
#include <cmath>

#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

namespace {

Error editError(const std::string& message) { return Error("transfer function", "", message); }

}  // namespace

uint64_t Histogram::peak() const { return counts.empty() ? 0 : *std::max_element(counts.begin(), counts.end()); }

float Histogram::height(size_t i, bool logScale) const {
  const uint64_t p = peak();
  if (i >= counts.size() || p == 0) return 0.0f;
  if (!logScale) return float(double(counts[i]) / double(p));
  return float(std::log1p(double(counts[i])) / std::log1p(double(p)));
}

Histogram computeHistogram(const VolumeGrid& grid, int bins, double lo, double hi) {
  return computeHistogram(grid.values(), bins, lo, hi);
}

Histogram computeHistogram(const std::vector<float>& values, int bins, double lo, double hi) {
  Histogram h;
  h.lo = lo;
  h.hi = hi > lo ? hi : lo + 1.0;
  h.counts.assign(size_t(std::max(1, bins)), 0);
  const double scale = double(h.counts.size()) / (h.hi - h.lo);
  const long last = long(h.counts.size()) - 1;
  for (float v : values) {
    const long b = std::clamp(long(std::floor((double(v) - h.lo) * scale)), 0L, last);
    ++h.counts[size_t(b)];
  }
  return h;
}

float OpacityScale::toScreen(double alpha) const {
  const double a = std::clamp(alpha, 0.0, 1.0);
  return float(power ? std::pow(a, 1.0 / double(gamma)) : a);
}

double OpacityScale::fromScreen(float y) const {
  const double s = std::clamp(double(y), 0.0, 1.0);
  return power ? std::pow(s, double(gamma)) : s;
}

TfEditModel::TfEditModel(const TransferFunction& tf, double dataLo, double dataHi)
    : opacity_(tf.opacityPoints()), colors_(tf.colorPoints()), dataLo_(dataLo), dataHi_(dataHi > dataLo ? dataHi : dataLo + 1.0) {}

Status TfEditModel::finite(double v, const char* what) {
  if (!std::isfinite(v) || std::abs(v) > 3.4e38) return editError(std::string(what) + " must be a finite number");
  return Ok{};
}

Status TfEditModel::addOpacityPoint(double value, double alpha) {
  if (Status s = finite(value, "a point's value"); !s) return s;
  if (!std::isfinite(alpha)) return editError("a point's opacity must be a finite number");
  const OpacityPoint p{value, std::clamp(alpha, 0.0, 1.0)};
  opacity_.insert(std::upper_bound(opacity_.begin(), opacity_.end(), p,
                                   [](const OpacityPoint& a, const OpacityPoint& b) { return a.value < b.value; }),
                  p);
  return Ok{};
}

Status TfEditModel::moveOpacityPoint(size_t i, double value, double alpha) {
  if (i >= opacity_.size()) return editError("no opacity point " + std::to_string(i));
  if (Status s = finite(value, "a point's value"); !s) return s;
  if (!std::isfinite(alpha)) return editError("a point's opacity must be a finite number");
  const double lo = i > 0 ? opacity_[i - 1].value : -3.4e38, hi = i + 1 < opacity_.size() ? opacity_[i + 1].value : 3.4e38;
  opacity_[i] = OpacityPoint{std::clamp(value, lo, hi), std::clamp(alpha, 0.0, 1.0)};
  return Ok{};
}

Status TfEditModel::removeOpacityPoint(size_t i) {
  if (i >= opacity_.size()) return editError("no opacity point " + std::to_string(i));
  if (opacity_.size() <= 2) return editError("a transfer function keeps at least two opacity points; move this one instead");
  opacity_.erase(opacity_.begin() + long(i));
  return Ok{};
}

Status TfEditModel::addColorStop(double value, const vec3& color) {
  if (Status s = finite(value, "a colour stop's value"); !s) return s;
  const ColorPoint p{value, glm::clamp(color, vec3(0.0f), vec3(1e9f))};
  colors_.insert(std::upper_bound(colors_.begin(), colors_.end(), p,
                                  [](const ColorPoint& a, const ColorPoint& b) { return a.value < b.value; }),
                 p);
  return Ok{};
}

Status TfEditModel::setColor(size_t i, const vec3& color) {
  if (i >= colors_.size()) return editError("no colour stop " + std::to_string(i));
  if (!std::isfinite(color.x) || !std::isfinite(color.y) || !std::isfinite(color.z))
    return editError("a colour must be finite");
  colors_[i].color = glm::clamp(color, vec3(0.0f), vec3(1e9f));
  return Ok{};
}

Status TfEditModel::moveColorStop(size_t i, double value) {
  if (i >= colors_.size()) return editError("no colour stop " + std::to_string(i));
  if (Status s = finite(value, "a colour stop's value"); !s) return s;
  const double lo = i > 0 ? colors_[i - 1].value : -3.4e38, hi = i + 1 < colors_.size() ? colors_[i + 1].value : 3.4e38;
  colors_[i].value = std::clamp(value, lo, hi);
  return Ok{};
}

Status TfEditModel::removeColorStop(size_t i) {
  if (i >= colors_.size()) return editError("no colour stop " + std::to_string(i));
  if (colors_.size() <= 1) return editError("a transfer function keeps at least one colour stop");
  colors_.erase(colors_.begin() + long(i));
  return Ok{};
}

double TfEditModel::pointsLo() const {
  double lo = INFINITY;
  for (const auto& p : opacity_) lo = std::min(lo, p.value);
  for (const auto& c : colors_) lo = std::min(lo, c.value);
  return lo;
}

double TfEditModel::pointsHi() const {
  double hi = -INFINITY;
  for (const auto& p : opacity_) hi = std::max(hi, p.value);
  for (const auto& c : colors_) hi = std::max(hi, c.value);
  return hi;
}

Status TfEditModel::windowLevel(double shift, double scale) {
  if (!std::isfinite(shift) || !std::isfinite(scale)) return editError("window/level needs finite numbers");
  if (scale <= 0.0) return editError("a window's width must be positive");
  const double lo = pointsLo(), hi = pointsHi();
  return setRange(lo + shift, lo + shift + (hi - lo) * scale);
}

Status TfEditModel::setRange(double lo, double hi) {
  if (Status s = finite(lo, "the range's low end"); !s) return s;
  if (Status s = finite(hi, "the range's high end"); !s) return s;
  if (hi < lo) return editError("inverted range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]: the low end must be below the high end");
  if (hi - lo <= 1e-12 * std::max(1.0, std::abs(lo))) return editError("zero-width range: the function needs some width to map onto");
  const double a = pointsLo(), b = pointsHi();
  const double width = b - a;
  auto map = [&](double v) { return width > 0.0 ? lo + (v - a) / width * (hi - lo) : 0.5 * (lo + hi); };
  for (auto& p : opacity_) p.value = map(p.value);
  for (auto& c : colors_) c.value = map(c.value);
  return Ok{};
}

Result<TransferFunction> TfEditModel::build(const std::string& name) const {
  if (opacity_.empty() || colors_.empty()) return editError("a transfer function needs an opacity point and a colour stop");
  return TransferFunction::create(colors_, opacity_, name);
}

int TfEditModel::nearestOpacityPoint(double value, double alpha, double valueRadius, double alphaRadius,
                                     const OpacityScale& scale) const {
  int best = -1;
  double bestD = 1.0;
  for (size_t i = 0; i < opacity_.size(); ++i) {
    const double dv = (opacity_[i].value - value) / valueRadius;
    const double da = (double(scale.toScreen(opacity_[i].alpha)) - double(scale.toScreen(alpha))) / alphaRadius;
    const double d = dv * dv + da * da;
    if (d <= bestD) {
      bestD = d;
      best = int(i);
    }
  }
  return best;
}

}  // namespace nimbus
