// Shared by the frame benchmarks: one frame of an engine, timed, with its profile.
#pragma once

#include <benchmark/benchmark.h>

#include <chrono>
#include <vector>

#include "nimbus/engine/engine.h"
#include "nimbus/engine/renderer.h"

namespace nimbus::bench {

struct TimedFrame {
  FrameProfile profile;
  double milliseconds = 0.0;  // update + extract + render
  // Milliseconds of a profiler entry (0 when the frame has none).
  double entry(const char* name) const {
    const ProfileEntry* e = profile.find(name);
    return e ? e->milliseconds : 0.0;
  }
};

// Renders the frame at scene time t (no output); reports a render error to `state`.
inline TimedFrame renderTimed(Engine& engine, Renderer& renderer, uint64_t index, double t, int width, int height,
                              benchmark::State* state = nullptr) {
  Profiler profiler;
  profiler.beginFrame(index, t);
  const auto start = std::chrono::steady_clock::now();
  engine.update(FrameTime{index, t, 0.0}, profiler);
  engine.prepareView(FrameTime{index, t, 0.0}, width, height, profiler);
  FrameDescription frame = engine.extract(FrameTime{index, t, 0.0}, width, height, profiler);
  FrameImage image;
  const Status s = renderer.render(frame, image, profiler);
  const auto end = std::chrono::steady_clock::now();
  profiler.endFrame();
  if (!s.ok() && state) state->SkipWithError(s.error().format().c_str());
  benchmark::DoNotOptimize(image.color.data());
  return TimedFrame{*profiler.lastFrame(), std::chrono::duration<double, std::milli>(end - start).count()};
}

// One untimed pass over the frames: derived data (tables, errors, BVHs) and
// frame-to-frame buffers are built there, so what follows is steady state.
inline void warmUp(Engine& engine, Renderer& renderer, const std::vector<double>& times, int width, int height) {
  for (double t : times) (void)renderTimed(engine, renderer, 0, t, width, height);
}

}  // namespace nimbus::bench
