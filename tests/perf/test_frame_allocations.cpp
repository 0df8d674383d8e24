// No allocation in per-frame hot paths (issue 18): a frame's heap
// allocations do not grow with its pixels. Every C++ allocation of this
// test binary is counted (operator new is replaced below); a scene's frame
// is rendered until the renderer's and the media's storage has grown to
// the image, then the allocations of three more frames of the same view
// are counted (the fewest of them), at two image sizes and two tile sizes. Per-pixel or per-tile allocations would
// differ by thousands (a quarter of the pixels, a quarter of the tiles);
// what a frame allocates once (the frame's description, the profiler's
// entries, per-entity lists) is the same at both sizes.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <new>

#include "nimbus/content/builtin_scenes.h"
#include "nimbus/content/engine_setup.h"
#include "nimbus/engine/renderer.h"

namespace {
std::atomic<uint64_t> gAllocations{0};

void* allocate(std::size_t n) {
  gAllocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* allocateAligned(std::size_t n, std::align_val_t a) {
  gAllocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t alignment = std::max(sizeof(void*), std::size_t(a));
  void* p = nullptr;
  if (posix_memalign(&p, alignment, n ? n : 1) != 0) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return allocate(n); }
void* operator new[](std::size_t n) { return allocate(n); }
void* operator new(std::size_t n, std::align_val_t a) { return allocateAligned(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return allocateAligned(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace nimbus {
namespace {

// Renders one view of a built-in scene with one engine and counts the
// heap allocations of its frames.
struct Counter {
  std::unique_ptr<Engine> engine;
  explicit Counter(const std::string& scene) {
    Result<Registry> registry = makeBuiltinScene(scene);
    EXPECT_TRUE(registry.ok());
    engine = createEngine(std::move(*registry));
  }
  // The fewest allocations of a frame among frames `counted` .. `frames` - 1
  // of `frames` frames at `time`, by one renderer. The fewest: a worker
  // thread may meet a kind of tile for the first time in a late frame and
  // grow its storage then (the tiles go to whichever worker is free); an
  // allocation made every frame shows in every one.
  uint64_t fewest(const RenderSettings& settings, int width, int height, double time, int counted, int frames) {
    Renderer renderer(settings);
    FrameImage image;
    uint64_t least = UINT64_MAX;
    for (int k = 0; k < frames; ++k) {
      Profiler profiler;
      const FrameTime ft{uint64_t(k), time, 0.0};
      const uint64_t before = gAllocations.load();
      profiler.beginFrame(ft.frameIndex, ft.seconds);
      engine->update(ft, profiler);
      engine->prepareView(ft, width, height, profiler);
      FrameDescription frame = engine->extract(ft, width, height, profiler);
      EXPECT_TRUE(renderer.render(frame, image, profiler).ok());
      profiler.endFrame();
      if (k >= counted) least = std::min(least, gAllocations.load() - before);
    }
    return least;
  }
};

// Measured (GCC 12, 2 threads, the view at 2 s): default 352-360, terrain
// 167, clouds 1118-1345 (fewer at the larger size); 16
// tiles of 32 pixels at the small size, 60 at the large, 900 of 8 pixels.
// So 16 allocations of slack: a per-tile allocation (+44 tiles at least)
// or a per-pixel one (+43200 pixels) fails.
constexpr uint64_t kSlack = 16;

TEST(FrameAllocations, DoNotGrowWithTheImageOrTheTiles) {
  for (const char* scene : {"default", "terrain", "clouds"}) {
    Counter counter(scene);
    const double time = 2.0;
    RenderSettings settings;
    const uint64_t small = counter.fewest(settings, 160, 90, time, 2, 5);
    const uint64_t large = counter.fewest(settings, 320, 180, time, 2, 5);
    settings.tileSize = 8;
    const uint64_t fineTiles = counter.fewest(settings, 320, 180, time, 2, 5);
    // Positive control: the first frame of a new renderer allocates its
    // storage, one buffer per tile's worker and per medium at least.
    settings.tileSize = 32;
    const uint64_t cold = counter.fewest(settings, 320, 180, time, 0, 1);
    std::printf("%s: %llu allocations at 160x90, %llu at 320x180, %llu with 8-pixel tiles, %llu cold\n", scene,
                (unsigned long long)small, (unsigned long long)large, (unsigned long long)fineTiles,
                (unsigned long long)cold);
    EXPECT_GT(cold, large) << scene << ": the counter sees the renderer's storage being made";
    EXPECT_LE(large, small + kSlack) << scene << ": a frame allocates more with more pixels";
    EXPECT_LE(fineTiles, large + kSlack) << scene << ": a frame allocates more with more tiles";
  }
}

}  // namespace
}  // namespace nimbus
