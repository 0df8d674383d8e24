// Image error against a reference, and the Pareto front of accuracy
// against time: the measures of `nimbus accuracy`.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "nimbus/engine/image.h"
#include "nimbus/engine/result.h"

namespace nimbus {

struct ImageError {
  double rmse = 0.0;     // linear HDR, over pixels and channels
  double maxAbs = 0.0;   // largest absolute channel difference, linear HDR
  double psnr = 0.0;     // dB, peak = the reference's largest channel value (inf when equal)
  double ssim = 1.0;     // mean SSIM of luminance (8x8 windows, stride 4), luminance / reference peak
};
// Same size required.
ImageError imageError(const FrameImage& test, const FrameImage& reference);

// Bilinear resampling (for the resolution-scale knob: render small, compare at full size).
FrameImage resampleImage(const FrameImage& image, int width, int height);

struct TradeoffPoint {
  double milliseconds = 0.0;
  double error = 0.0;
};
// Indices of the points no other point beats in both time and error, by increasing time.
std::vector<size_t> paretoFront(const std::vector<TradeoffPoint>& points);

// A `nimbus accuracy` report (accuracy.json) as `render --max-error` reads
// it: the scene and size it was measured at, and each configuration's
// label, error, time, place on the front and knob values.
struct AccuracyReport {
  struct Configuration {
    std::string label;
    double rmse = 0.0, ms = 0.0;
    bool front = false;
    std::vector<std::pair<std::string, double>> values;
  };
  std::string scene;
  std::string path;  // the camera path it was measured on ("the scene's own" or a file / builtin:<name>)
  int width = 0, height = 0;
  std::vector<Configuration> configurations;
};
Result<AccuracyReport> parseAccuracyReport(const std::string& text, const std::string& source);

}  // namespace nimbus
