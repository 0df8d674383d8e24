#include "accuracy_support.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "nimbus/engine/renderer.h"
#include "nimbus/perf/run.h"

namespace nimbus::app {

FrameTimes renderFrames(Engine& engine, const RenderConfig& config, const std::vector<double>& times, int width,
                        int height, int repeat, std::vector<FrameImage>& images, Status& status) {
  RenderSettings s = config.settings;
  Renderer renderer(s);
  const int w = std::max(1, int(std::lround(width * config.resolutionScale)));
  const int h = std::max(1, int(std::lround(height * config.resolutionScale)));
  images.clear();
  std::vector<double> ms;
  for (int pass = 0; pass <= repeat; ++pass)  // pass 0 builds tables and caches; then `repeat` timed passes
    for (size_t i = 0; i < times.size(); ++i) {
      Profiler profiler;
      profiler.beginFrame(i, times[i]);
      const auto start = std::chrono::steady_clock::now();
      const FrameTime ft{uint64_t(i), times[i], 0.0};
      engine.update(ft, profiler);
      engine.prepareView(ft, w, h, profiler);
      FrameDescription frame = engine.extract(ft, w, h, profiler);
      FrameImage image;
      status = renderer.render(frame, image, profiler);
      profiler.endFrame();
      if (!status) return {};
      if (pass >= 1) ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
      if (pass == std::min(1, repeat))
        images.push_back(w == width && h == height ? std::move(image) : resampleImage(image, width, height));
    }
  if (ms.empty()) return {};
  return FrameTimes{percentile(ms, 0.5), percentile(ms, 0.1), percentile(ms, 0.9)};
}

ImageError aggregate(const std::vector<FrameImage>& images, const std::vector<FrameImage>& refs) {
  ImageError total;
  double mse = 0.0, peak = 0.0, ssim = 0.0;
  for (size_t i = 0; i < refs.size(); ++i) {
    const ImageError e = imageError(images[i], refs[i]);
    mse += e.rmse * e.rmse;
    total.maxAbs = std::max(total.maxAbs, e.maxAbs);
    ssim += e.ssim;
    for (const vec3& c : refs[i].color) peak = std::max({peak, double(c.x), double(c.y), double(c.z)});
  }
  total.rmse = std::sqrt(mse / double(refs.size()));
  total.psnr = total.rmse > 0 ? 20.0 * std::log10(std::max(peak, 1e-12) / total.rmse) : INFINITY;
  total.ssim = ssim / double(refs.size());
  return total;
}

}  // namespace nimbus::app
