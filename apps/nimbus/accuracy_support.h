// What `nimbus accuracy` and `render --max-error` share: rendering a set of
// frames with one configuration (median time, images at full size) and the
// error of a set of images against the reference's.
#pragma once

#include <vector>

#include "nimbus/content/knobs.h"
#include "nimbus/engine/engine.h"
#include "nimbus/engine/image.h"
#include "nimbus/engine/result.h"
#include "nimbus/perf/accuracy.h"

namespace nimbus::app {

// Renders `times` with `config` at width x height (rendered at the
// configuration's resolution scale, resampled to full size): one pass to
// build tables and caches, then `repeat` timed passes. Returns the median
// frame time (update, view, extract, render) in ms with its 10th and 90th
// percentiles; `images` gets the first timed pass's frames. With repeat 0
// the one pass gives the images and the times are 0.
struct FrameTimes {
  double median = 0.0, p10 = 0.0, p90 = 0.0;  // ms over every timed frame of every pass
};
FrameTimes renderFrames(Engine& engine, const RenderConfig& config, const std::vector<double>& times, int width,
                        int height, int repeat, std::vector<FrameImage>& images, Status& status);

// RMSE over all the frames' pixels and channels, the largest difference,
// PSNR (peak: the references' brightest channel) and mean SSIM.
ImageError aggregate(const std::vector<FrameImage>& images, const std::vector<FrameImage>& refs);

}  // namespace nimbus::app
