#include "nimbus/perf/accuracy.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "nimbus/engine/check.h"
#include "nimbus/engine/json_reader.h"

namespace nimbus {

namespace {
double luma(const vec3& c) { return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z; }
}  // namespace

ImageError imageError(const FrameImage& test, const FrameImage& ref) {
  NIMBUS_CHECK(test.width == ref.width && test.height == ref.height);
  ImageError e;
  double sum = 0.0, peak = 0.0;
  for (size_t i = 0; i < ref.color.size(); ++i) {
    const vec3 d = test.color[i] - ref.color[i];
    for (int c = 0; c < 3; ++c) {
      sum += double(d[c]) * double(d[c]);
      e.maxAbs = std::max(e.maxAbs, double(std::abs(d[c])));
      peak = std::max(peak, double(ref.color[i][c]));
    }
  }
  e.rmse = std::sqrt(sum / double(std::max<size_t>(1, 3 * ref.color.size())));
  e.psnr = e.rmse > 0.0 ? 20.0 * std::log10(std::max(peak, 1e-12) / e.rmse) : std::numeric_limits<double>::infinity();
  // SSIM on luminance scaled to [0, 1] by the reference peak (dynamic range L = 1).
  const double scale = 1.0 / std::max(peak, 1e-12), c1 = 1e-4, c2 = 9e-4;
  const int win = 8, stride = 4;
  double total = 0.0;
  int windows = 0;
  for (int y0 = 0; y0 + win <= ref.height; y0 += stride)
    for (int x0 = 0; x0 + win <= ref.width; x0 += stride) {
      double ma = 0, mb = 0, va = 0, vb = 0, cov = 0;
      for (int y = y0; y < y0 + win; ++y)
        for (int x = x0; x < x0 + win; ++x) {
          ma += luma(test.at(x, y)) * scale;
          mb += luma(ref.at(x, y)) * scale;
        }
      const double n = double(win * win);
      ma /= n;
      mb /= n;
      for (int y = y0; y < y0 + win; ++y)
        for (int x = x0; x < x0 + win; ++x) {
          const double a = luma(test.at(x, y)) * scale - ma, b = luma(ref.at(x, y)) * scale - mb;
          va += a * a;
          vb += b * b;
          cov += a * b;
        }
      va /= n - 1;
      vb /= n - 1;
      cov /= n - 1;
      total += ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
      ++windows;
    }
  e.ssim = windows ? total / windows : 1.0;
  return e;
}

FrameImage resampleImage(const FrameImage& image, int width, int height) {
  FrameImage out;
  out.resize(width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float sx = std::clamp((float(x) + 0.5f) * float(image.width) / float(width) - 0.5f, 0.0f, float(image.width - 1));
      const float sy = std::clamp((float(y) + 0.5f) * float(image.height) / float(height) - 0.5f, 0.0f, float(image.height - 1));
      const int x0 = std::min(int(sx), image.width - 1), y0 = std::min(int(sy), image.height - 1);
      const int x1 = std::min(x0 + 1, image.width - 1), y1 = std::min(y0 + 1, image.height - 1);
      const float fx = sx - float(x0), fy = sy - float(y0);
      out.at(x, y) = (1 - fy) * ((1 - fx) * image.at(x0, y0) + fx * image.at(x1, y0)) +
                     fy * ((1 - fx) * image.at(x0, y1) + fx * image.at(x1, y1));
      const size_t i = size_t(y) * size_t(width) + size_t(x);
      out.depth[i] = image.depth[size_t(y0) * size_t(image.width) + size_t(x0)];
    }
  return out;
}

std::vector<size_t> paretoFront(const std::vector<TradeoffPoint>& points) {
  std::vector<size_t> order(points.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return points[a].milliseconds != points[b].milliseconds ? points[a].milliseconds < points[b].milliseconds
                                                            : points[a].error < points[b].error;
  });
  std::vector<size_t> front;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i : order)
    if (points[i].error < best) {
      front.push_back(i);
      best = points[i].error;
    }
  return front;
}

Result<AccuracyReport> parseAccuracyReport(const std::string& text, const std::string& source) {
  Result<std::shared_ptr<JsonDocument>> doc = JsonDocument::parse(text, source);
  if (!doc) return doc.error();
  JsonDiagnostics diag(source);
  JsonObjectReader j((*doc)->root(), "", diag);
  if (j.string("format", "") != "nimbus-accuracy") return Error(source, "/format", "not a `nimbus accuracy` report");
  AccuracyReport report;
  report.scene = j.string("scene", "?");
  report.path = j.string("path", "the scene's own");
  if (const auto size = j.integers("size", 2, 1, 1 << 20)) {
    report.width = int((*size)[0]);
    report.height = int((*size)[1]);
  }
  if (!j.has("configurations")) j.error("", "missing key 'configurations'");
  j.objects("configurations", [&](JsonObjectReader& c, size_t) {
    AccuracyReport::Configuration m;
    for (const char* key : {"label", "rmse", "ms", "values"})
      if (!c.has(key)) c.error("", std::string("missing key '") + key + "'");
    m.label = c.string("label", "");
    m.rmse = c.numberInRange("rmse", 0.0, 0.0, INFINITY);
    m.ms = c.numberInRange("ms", 0.0, 0.0, INFINITY);
    m.front = c.boolean("front", false);
    if (const nlohmann::json* values = c.raw("values")) {
      if (!values->is_object()) {
        c.error("values", "expected an object of knob values");
      } else {
        for (const auto& [name, value] : values->items()) {
          if (!value.is_number() || !std::isfinite(value.get<double>()))
            c.error("values", "'" + name + "': expected a finite number");
          else
            m.values.emplace_back(name, value.get<double>());
        }
      }
    }
    report.configurations.push_back(std::move(m));
  });
  if (!diag.ok()) return diag.errors();
  return report;
}

}  // namespace nimbus
