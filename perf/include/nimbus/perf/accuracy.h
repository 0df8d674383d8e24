// Image error against a reference, and the Pareto front of accuracy
// against time: the measures of `nimbus accuracy`.
#pragma once

#include <string>
#include <vector>

#include "nimbus/engine/image.h"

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

}  // namespace nimbus
