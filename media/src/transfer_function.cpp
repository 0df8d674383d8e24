#include "nimbus/media/transfer_function.h"

#include <algorithm>

#include <nlohmann/json.hpp>

namespace nimbus {

namespace {

template <class P>
void sortPoints(std::vector<P>& points) {
  std::stable_sort(points.begin(), points.end(), [](const P& a, const P& b) { return a.value < b.value; });
}

// Index i of the segment [v_i, v_{i+1}] holding s (values sorted); -1 before
// the first point, n-1 after the last.
template <class P>
int segmentIndex(const std::vector<P>& points, double s) {
  if (s < points.front().value) return -1;
  // Last point with value <= s.
  auto it = std::upper_bound(points.begin(), points.end(), s, [](double x, const P& p) { return x < p.value; });
  return int(it - points.begin()) - 1;
}

uint64_t fnv(uint64_t h, const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace

Result<TransferFunction> TransferFunction::create(std::vector<ColorPoint> colors, std::vector<OpacityPoint> opacities,
                                                  std::string name) {
  if (colors.empty()) return Error("", "", "a transfer function needs at least one colour point");
  if (opacities.empty()) return Error("", "", "a transfer function needs at least one opacity point");
  for (const ColorPoint& c : colors) {
    if (!std::isfinite(c.value) || !std::isfinite(c.color.r) || !std::isfinite(c.color.g) || !std::isfinite(c.color.b))
      return Error("", "", "colour points must be finite");
    if (c.color.r < 0 || c.color.g < 0 || c.color.b < 0) return Error("", "", "colours must be >= 0");
  }
  for (const OpacityPoint& o : opacities) {
    if (!std::isfinite(o.value) || !std::isfinite(o.alpha)) return Error("", "", "opacity points must be finite");
    if (o.alpha < 0.0 || o.alpha > 1.0) return Error("", "", "opacities must be in [0, 1]");
  }
  TransferFunction tf;
  sortPoints(colors);
  sortPoints(opacities);
  tf.colors_ = std::move(colors);
  tf.opacities_ = std::move(opacities);
  tf.name_ = std::move(name);
  for (const OpacityPoint& o : tf.opacities_) tf.tau_.push_back(-std::log1p(-std::min(o.alpha, kMaxAlpha)));
  uint64_t h = 1469598103934665603ull;
  for (const ColorPoint& c : tf.colors_) {
    h = fnv(h, &c.value, sizeof c.value);
    h = fnv(h, &c.color, sizeof c.color);
  }
  h = fnv(h, "|", 1);
  for (const OpacityPoint& o : tf.opacities_) {
    h = fnv(h, &o.value, sizeof o.value);
    h = fnv(h, &o.alpha, sizeof o.alpha);
  }
  tf.hash_ = h;
  return tf;
}

double TransferFunction::extinction(double s) const {
  const int i = segmentIndex(opacities_, s);
  if (i < 0) return tau_.front();
  if (size_t(i) + 1 >= opacities_.size()) return tau_.back();
  const double v0 = opacities_[size_t(i)].value, v1 = opacities_[size_t(i) + 1].value;
  if (v1 <= v0) return tau_[size_t(i) + 1];
  const double w = (s - v0) / (v1 - v0);
  return tau_[size_t(i)] + w * (tau_[size_t(i) + 1] - tau_[size_t(i)]);
}

double TransferFunction::alpha(double s) const { return -std::expm1(-extinction(s)); }

vec3 TransferFunction::color(double s) const {
  const int i = segmentIndex(colors_, s);
  if (i < 0) return colors_.front().color;
  if (size_t(i) + 1 >= colors_.size()) return colors_.back().color;
  const double v0 = colors_[size_t(i)].value, v1 = colors_[size_t(i) + 1].value;
  if (v1 <= v0) return colors_[size_t(i) + 1].color;
  const float w = float((s - v0) / (v1 - v0));
  return glm::mix(colors_[size_t(i)].color, colors_[size_t(i) + 1].color, w);
}

double TransferFunction::integrateExtinction(double a, double b) const {
  if (!(b > a)) return 0.0;
  // tau is linear between consecutive breakpoints: the trapezoid rule is exact.
  double sum = 0.0;
  double x0 = a, t0 = extinction(a);
  auto to = [&](double x1) {
    // tau just left of x1 (a step at x1 belongs to the right side).
    const int i = segmentIndex(opacities_, std::nextafter(x1, -INFINITY));
    double t1;
    if (i < 0) t1 = tau_.front();
    else if (size_t(i) + 1 >= opacities_.size()) t1 = tau_.back();
    else {
      const double v0 = opacities_[size_t(i)].value, v1 = opacities_[size_t(i) + 1].value;
      t1 = v1 <= v0 ? tau_[size_t(i) + 1] : tau_[size_t(i)] + (x1 - v0) / (v1 - v0) * (tau_[size_t(i) + 1] - tau_[size_t(i)]);
    }
    sum += 0.5 * (t0 + t1) * (x1 - x0);
    x0 = x1;
    t0 = extinction(x1);
  };
  for (const OpacityPoint& o : opacities_)
    if (o.value > a && o.value < b) to(o.value);
  to(b);
  return sum;
}

dvec3 TransferFunction::integrateEmission(double a, double b) const {
  if (!(b > a)) return dvec3(0.0);
  // tau and colour are both linear between the merged breakpoints, so their
  // product is quadratic there and Simpson's rule is exact. Steps are handled
  // by evaluating just inside each piece.
  std::vector<double> cuts = {a, b};
  for (const OpacityPoint& o : opacities_)
    if (o.value > a && o.value < b) cuts.push_back(o.value);
  for (const ColorPoint& c : colors_)
    if (c.value > a && c.value < b) cuts.push_back(c.value);
  std::sort(cuts.begin(), cuts.end());
  dvec3 sum(0.0);
  for (size_t k = 0; k + 1 < cuts.size(); ++k) {
    const double x0 = cuts[k], x1 = cuts[k + 1];
    if (!(x1 > x0)) continue;
    const double h = x1 - x0;
    // Ends evaluated a hair inside so that a step at a cut is assigned correctly.
    const double e0 = std::nextafter(x0, x1), e1 = std::nextafter(x1, x0), m = 0.5 * (x0 + x1);
    const dvec3 f0 = extinction(e0) * dvec3(color(e0)), f1 = extinction(e1) * dvec3(color(e1)),
                fm = extinction(m) * dvec3(color(m));
    sum += (h / 6.0) * (f0 + 4.0 * fm + f1);
  }
  return sum;
}

double TransferFunction::maxExtinction(double a, double b) const {
  if (b < a) std::swap(a, b);
  double m = std::max(extinction(a), extinction(b));
  for (size_t i = 0; i < opacities_.size(); ++i)
    if (opacities_[i].value >= a && opacities_[i].value <= b) m = std::max(m, tau_[i]);
  return m;
}

vec3 TransferFunction::maxColor() const {
  vec3 m(0.0f);
  for (const ColorPoint& c : colors_) m = glm::max(m, c.color);
  return m;
}

double TransferFunction::minValue() const { return std::min(colors_.front().value, opacities_.front().value); }
double TransferFunction::maxValue() const { return std::max(colors_.back().value, opacities_.back().value); }

TransferFunction TransferFunction::rescaled(double a0, double a1, double b0, double b1) const {
  auto map = [&](double v) { return b0 + (v - a0) / (a1 - a0) * (b1 - b0); };
  std::vector<ColorPoint> c = colors_;
  std::vector<OpacityPoint> o = opacities_;
  for (ColorPoint& p : c) p.value = map(p.value);
  for (OpacityPoint& p : o) p.value = map(p.value);
  return create(std::move(c), std::move(o), name_).value();
}

TransferFunction TransferFunction::windowed(double lo, double hi) const {
  // tau is linear between points, so the points at lo and hi carry the
  // opacity the function has there (unless it has points there, kept with
  // any step they make) and nothing inside changes; the zeros sit one ulp
  // outside, so that lo and hi themselves are selected.
  auto alphaAt = [&](double s) { return std::min(1.0 - std::exp(-extinction(s)), kMaxAlpha); };
  auto has = [&](double v) {
    for (const OpacityPoint& p : opacities_)
      if (p.value == v) return true;
    return false;
  };
  std::vector<OpacityPoint> o{{std::nextafter(lo, -INFINITY), 0.0}};
  if (!has(lo)) o.push_back({lo, alphaAt(lo)});
  for (const OpacityPoint& p : opacities_)
    if (p.value >= lo && p.value <= hi) o.push_back(p);
  if (!has(hi)) o.push_back({hi, alphaAt(hi)});
  o.push_back({std::nextafter(hi, INFINITY), 0.0});
  return create(colors_, std::move(o), name_).value();
}

std::vector<std::string> transferFunctionPresetNames() {
  return {"ct-bone", "ct-soft-tissue", "mri-brain", "mri-head", "mri-anatomy", "cloud", "grey-ramp"};
}

Result<TransferFunction> transferFunctionPreset(const std::string& name) {
  // Written for data normalised to [0, 1].
  if (name == "ct-bone")
    return TransferFunction::create({{0.0, {0.0f, 0.0f, 0.0f}}, {0.35, {0.75f, 0.45f, 0.35f}}, {0.6, {0.95f, 0.9f, 0.8f}},
                                     {1.0, {1.0f, 1.0f, 0.95f}}},
                                    {{0.0, 0.0}, {0.3, 0.0}, {0.4, 0.02}, {0.55, 0.05}, {0.6, 0.9}, {1.0, 1.0}}, name);
  if (name == "ct-soft-tissue")
    return TransferFunction::create({{0.0, {0.0f, 0.0f, 0.0f}}, {0.3, {0.85f, 0.5f, 0.4f}}, {0.5, {0.9f, 0.75f, 0.6f}},
                                     {1.0, {1.0f, 1.0f, 1.0f}}},
                                    {{0.0, 0.0}, {0.2, 0.0}, {0.3, 0.15}, {0.5, 0.3}, {1.0, 0.9}}, name);
  if (name == "mri-brain")
    // T1: background and CSF dark and clear, grey matter faint, white matter denser and brighter.
    return TransferFunction::create({{0.0, {0.0f, 0.0f, 0.0f}}, {0.3, {0.55f, 0.35f, 0.3f}}, {0.55, {0.85f, 0.7f, 0.6f}},
                                     {0.75, {0.98f, 0.95f, 0.9f}}, {1.0, {1.0f, 1.0f, 1.0f}}},
                                    {{0.0, 0.0}, {0.28, 0.0}, {0.4, 0.04}, {0.6, 0.1}, {0.75, 0.5}, {1.0, 0.8}}, name);
  if (name == "mri-head")
    // T1 with the scalp and face: the skin surface in skin tones (fat under
    // the skin is bright in T1, so high values stay warm too), brain behind it.
    return TransferFunction::create({{0.0, {0.0f, 0.0f, 0.0f}}, {0.12, {0.5f, 0.25f, 0.2f}}, {0.3, {0.8f, 0.5f, 0.38f}},
                                     {0.6, {0.85f, 0.58f, 0.45f}}, {1.0, {0.95f, 0.78f, 0.68f}}},
                                    {{0.0, 0.0}, {0.1, 0.0}, {0.2, 0.06}, {0.45, 0.08}, {0.7, 0.4}, {1.0, 0.8}}, name);
  if (name == "mri-anatomy")
    // T1 for a cut-away (a cutting plane through the head): every tissue
    // dense enough to read on the cut face. CSF and the skull (dark in T1)
    // a faint blue-grey band, grey matter pinkish, white matter near white,
    // the fat under the skin warm; the air clear. Tuned on Colin27 (ch2)
    // mapped onto its robust range: the mid-sagittal section shows the gyri,
    // the corpus callosum, the cerebellum and brainstem, the skull and scalp
    // (builtin:volume-head-cutaway).
    return TransferFunction::create({{0.0, {0.0f, 0.0f, 0.0f}}, {0.1, {0.35f, 0.38f, 0.45f}}, {0.34, {0.78f, 0.58f, 0.52f}},
                                     {0.55, {0.97f, 0.93f, 0.87f}}, {0.79, {0.95f, 0.74f, 0.6f}}, {1.0, {1.0f, 0.85f, 0.75f}}},
                                    {{0.0, 0.0}, {0.08, 0.0}, {0.15, 0.04}, {0.28, 0.04}, {0.39, 0.35}, {0.55, 0.7},
                                     {0.7, 0.75}, {0.81, 0.95}, {1.0, 1.0}},
                                    name);
  if (name == "cloud")
    return TransferFunction::create({{0.0, {1.0f, 1.0f, 1.0f}}, {1.0, {1.0f, 1.0f, 1.0f}}},
                                    {{0.0, 0.0}, {0.05, 0.0}, {0.4, 0.3}, {1.0, 0.9}}, name);
  if (name == "grey-ramp")
    return TransferFunction::create({{0.0, {0.0f, 0.0f, 0.0f}}, {1.0, {1.0f, 1.0f, 1.0f}}}, {{0.0, 0.0}, {1.0, 0.5}},
                                    name);
  std::string list;
  for (const std::string& n : transferFunctionPresetNames()) list += (list.empty() ? "" : ", ") + n;
  return Error("", "", "unknown transfer-function preset '" + name + "' (known: " + list + ")");
}

std::optional<TransferFunction> readTransferFunction(JsonObjectReader& r) {
  const size_t before = r.diagnostics().count();
  std::optional<TransferFunction> out;
  if (r.has("preset")) {
    const std::string preset = r.choice("preset", "grey-ramp", transferFunctionPresetNames());
    Result<TransferFunction> tf = transferFunctionPreset(preset);
    if (tf) {
      out = *tf;
      if (const auto range = r.numbers("range", 2)) {
        if (!((*range)[1] > (*range)[0]))
          r.error("range", "must be [low, high] with high > low");
        else
          out = out->rescaled(0.0, 1.0, (*range)[0], (*range)[1]);
      }
    }
    if (r.has("colors") || r.has("opacities")) r.error("preset", "give either 'preset' or 'colors' and 'opacities'");
  } else {
    std::vector<ColorPoint> colors;
    std::vector<OpacityPoint> opacities;
    auto readRows = [&](const char* key, size_t width) {
      std::vector<std::vector<double>> rows;
      const nlohmann::json* v = r.raw(key);
      if (!v) {
        r.error("", std::string("missing key '") + key + "'");
        return rows;
      }
      if (!v->is_array() || v->empty()) {
        r.error(key, "expected a non-empty array of [value, ...] rows");
        return rows;
      }
      for (size_t i = 0; i < v->size(); ++i) {
        const nlohmann::json& row = (*v)[i];
        bool ok = row.is_array() && row.size() == width;
        for (size_t k = 0; ok && k < width; ++k) ok = row[k].is_number() && std::isfinite(row[k].get<double>());
        if (!ok) {
          r.diagnostics().error(r.pointer(key) + "/" + std::to_string(i),
                                "expected [" + std::string(width == 4 ? "value, r, g, b" : "value, alpha") +
                                    "] of finite numbers");
          continue;
        }
        std::vector<double> x;
        for (size_t k = 0; k < width; ++k) x.push_back(row[k].get<double>());
        rows.push_back(x);
      }
      return rows;
    };
    for (const auto& row : readRows("colors", 4)) {
      if (row[1] < 0 || row[2] < 0 || row[3] < 0) {
        r.error("colors", "colour components must be >= 0");
        continue;
      }
      colors.push_back({row[0], vec3(float(row[1]), float(row[2]), float(row[3]))});
    }
    const auto opacityRows = readRows("opacities", 2);
    for (size_t i = 0; i < opacityRows.size(); ++i) {
      const auto& row = opacityRows[i];
      if (row[1] < 0 || row[1] > 1) {
        r.diagnostics().error(r.pointer("opacities") + "/" + std::to_string(i) + "/1",
                              "opacity must be in [0, 1], got " + std::to_string(row[1]));
        continue;
      }
      opacities.push_back({row[0], row[1]});
    }
    if (r.diagnostics().count() == before) {
      Result<TransferFunction> tf = TransferFunction::create(colors, opacities, r.string("name", ""));
      if (!tf)
        r.error("", tf.error().diagnostics().front().message);
      else
        out = *tf;
    }
  }
  (void)r.string("name");
  r.finish();
  if (r.diagnostics().count() != before) return std::nullopt;
  return out;
}

Result<TransferFunction> loadTransferFunction(const std::filesystem::path& file) {
  Result<std::shared_ptr<JsonDocument>> doc = JsonDocument::load(file);
  if (!doc) return doc.error();
  JsonDiagnostics diag(file.string());
  JsonObjectReader root((*doc)->root(), "", diag);
  if (root.has("format") && root.string("format", "") != "nimbus-transfer-function")
    root.error("format", "expected \"nimbus-transfer-function\"");
  std::optional<TransferFunction> tf = readTransferFunction(root);
  if (!tf) return diag.errors();
  return *tf;
}

std::string transferFunctionToJson(const TransferFunction& tf) {
  nlohmann::json colors = nlohmann::json::array(), opacities = nlohmann::json::array();
  for (const ColorPoint& c : tf.colorPoints()) colors.push_back({c.value, c.color.r, c.color.g, c.color.b});
  for (const OpacityPoint& o : tf.opacityPoints()) opacities.push_back({o.value, o.alpha});
  nlohmann::json j;
  j["format"] = "nimbus-transfer-function";
  if (!tf.name().empty()) j["name"] = tf.name();
  j["colors"] = colors;
  j["opacities"] = opacities;
  return j.dump(2) + "\n";
}

}  // namespace nimbus
