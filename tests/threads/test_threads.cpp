// nimbus's own threaded code: the loops of parallel.h, and every stage that
// runs them (surface and media tiles, media shadow maps, the sun-space depth
// map and light shafts, terrain refinement and fog prisms, cloud lighting,
// octree and projected-tetrahedra raster, pre-integration tables, gradients,
// bricks, shear-warp, visible isosurfaces), on 1, 2 and 4 threads, plus two
// engines rendering at once from their own threads over shared assets.
//
// In the normal build these are determinism tests. scripts/tsan.sh builds
// them with ThreadSanitizer, where parallel.h runs the loops on
// std::threads (TSan cannot see oneTBB's synchronisation); any data race in
// those stages then fails the run, whatever the images say.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include "nimbus/content/engine_setup.h"
#include "nimbus/content/phantoms.h"
#include "nimbus/content/test_scenes.h"
#include "nimbus/engine/hash.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/media/transfer_function.h"
#include "nimbus/volumes/erosion.h"
#include "test_support.h"
#include "../volumes/volume_test_scene.h"

#if defined(__SANITIZE_THREAD__)
#define NIMBUS_UNDER_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define NIMBUS_UNDER_TSAN 1
#endif
#endif

namespace nimbus {
namespace {

// Positive control of the TSan job: a loop body that writes one shared
// counter without synchronisation is reported (the child process dies
// with TSan's report), so the job sees through parallelFor to the bodies.
TEST(Parallel, ThreadSanitizerReportsARacyBody) {
#ifndef NIMBUS_UNDER_TSAN
  GTEST_SKIP() << "only under ThreadSanitizer (scripts/tsan.sh)";
#else
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(
      {
        long shared = 0;
        ThreadArena arena(4);
        arena.execute([&] {
          parallelFor(0, 4000, 1, [&](IndexRange r) {
            // The first chunk waits, so that other workers take chunks meanwhile.
            if (r.begin() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
            for (int i = r.begin(); i != r.end(); ++i) shared = shared + 1;
          }, Partition::Simple);
        });
        std::printf("%ld\n", shared);
      },
      "data race");
#endif
}

TEST(Parallel, EveryIndexRunsOnceInChunksTheGrainAllows) {
  for (Partition partition : {Partition::Auto, Partition::Simple})
    for (int n : {0, 1, 7, 100, 1001})
      for (int grain : {1, 3, 64}) {
        std::vector<std::atomic<int>> visits(size_t(n) + 10);
        std::atomic<int> largestChunk{0}, emptyChunks{0};
        parallelFor(
            5, 5 + n, grain,
            [&](IndexRange r) {
              if (r.size() <= 0) ++emptyChunks;
              int seen = largestChunk.load();
              while (r.size() > seen && !largestChunk.compare_exchange_weak(seen, r.size())) {
              }
              for (int i = r.begin(); i != r.end(); ++i) ++visits[size_t(i - 5)];
            },
            partition);
        for (int i = 0; i < n; ++i) ASSERT_EQ(visits[size_t(i)].load(), 1) << "index " << i << " of " << n;
        EXPECT_EQ(emptyChunks.load(), 0);
        if (partition == Partition::Simple) {
          EXPECT_LE(largestChunk.load(), grain) << "n " << n;
        }
      }
}

// An arena of two runs a loop on at most two threads, and (positive
// control) really on two: the first chunk waits until another thread has
// taken a chunk.
TEST(Parallel, ArenaRunsLoopsOnItsThreadsOnly) {
  std::mutex mutex;
  std::set<std::thread::id> ids;
  ThreadArena arena(2);
  EXPECT_EQ(arena.threads(), 2);
  // oneTBB gives an arena no more threads than the machine has cores.
  const size_t expected = kStdThreadBackend ? 2u : size_t(std::min(2, defaultConcurrency()));
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);  // once, for the whole loop
  arena.execute([&] {
    parallelFor(0, 64, 1, [&](IndexRange) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        ids.insert(std::this_thread::get_id());
      }
      while (expected > 1 && std::chrono::steady_clock::now() < until) {
        {
          std::lock_guard<std::mutex> lock(mutex);
          if (ids.size() >= 2) break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    }, Partition::Simple);
  });
  EXPECT_EQ(ids.size(), expected);
}

TEST(Parallel, NestedLoopsRunAndExceptionsReachTheCaller) {
  std::vector<std::atomic<int>> visits(40 * 30);
  parallelFor(0, 40, 1, [&](IndexRange outer) {
    for (int i = outer.begin(); i != outer.end(); ++i)
      parallelFor(0, 30, 4, [&](IndexRange inner) {
        for (int j = inner.begin(); j != inner.end(); ++j) ++visits[size_t(i * 30 + j)];
      });
  });
  for (const auto& v : visits) ASSERT_EQ(v.load(), 1);
  EXPECT_THROW(parallelFor(0, 100, 1,
                           [&](IndexRange r) {
                             if (r.begin() <= 57 && 57 < r.end()) throw std::runtime_error("index 57");
                           }),
               std::runtime_error);
}

// Each worker gets its own item (plain, unsynchronised counters lose
// nothing), and items are kept from loop to loop (no more of them than
// workers, however many loops ran).
TEST(Parallel, PerWorkerItemsAreOwnedByOneWorkerAndKept) {
  struct Counter {
    long count = 0;
  };
  PerWorker<Counter> perWorker;
  ThreadArena arena(4);
  for (int loop = 0; loop < 20; ++loop)
    arena.execute([&] {
      parallelFor(0, 1000, 1, [&](IndexRange r) {
        Counter& c = perWorker.local();
        for (int i = r.begin(); i != r.end(); ++i) ++c.count;
      });
    });
  long total = 0;
  int items = 0;
  perWorker.forEach([&](Counter& c) {
    total += c.count;
    ++items;
  });
  EXPECT_EQ(total, 20 * 1000);
  EXPECT_GE(items, 1);
  EXPECT_LE(items, std::max(4, defaultConcurrency()));
}

// ShardedCounter: the first threads to add own a shard each (a plain load
// and store), later ones share one (atomic adds). 40 threads, more than
// the 16 shards, add at once and every add counts. A mutant that let two
// threads share an owned shard lost adds under scripts/tsan.sh (whose
// slower threads interleave); in the normal build its threads seldom
// overlap.
TEST(Parallel, ShardedCounterCountsEveryAddOfManyThreads) {
  ShardedCounter counter;
  counter.add(1);  // this thread's own
  constexpr int kThreads = 40, kAdds = 200000;
  std::atomic<bool> go{false};  // all start together, so that adds overlap
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&counter, &go, t] {
      while (!go.load(std::memory_order_acquire)) std::this_thread::yield();
      for (int i = 0; i < kAdds; ++i) counter.add(uint64_t(t + 1));
    });
  go.store(true, std::memory_order_release);
  for (std::thread& t : threads) t.join();
  uint64_t expected = 1;
  for (int t = 0; t < kThreads; ++t) expected += uint64_t(kAdds) * uint64_t(t + 1);
  EXPECT_EQ(counter.total(), expected);
}

// ------------------------------------------------------------ the stages

struct Rendered {
  uint64_t digest = 0;
  Profiler profile;
};

Rendered renderWith(Engine& engine, int threads, double time, RenderSettings s = {}, int width = 72, int height = 48) {
  Rendered out;
  s.threads = threads;
  s.tileSize = 16;
  out.digest = imageDigest(test::renderFrame(engine, width, height, time, s, &out.profile));
  return out;
}

// Renders on 1, 2 and 4 threads (one engine, frame-to-frame state kept as
// in a flythrough) and expects one image; returns the 1-thread profile.
Profiler sameOnAllThreadCounts(Engine& engine, double time, const RenderSettings& s, const std::string& what) {
  Rendered one = renderWith(engine, 1, time, s);
  for (int threads : {2, 4}) EXPECT_EQ(renderWith(engine, threads, time, s).digest, one.digest) << what << ", " << threads << " threads";
  return std::move(one.profile);
}

// Terrain C-LOD refinement, tiles, ground-fog prisms with light shafts at
// their vertices (coarse) and along the rays (fine), the surfaces'
// sun-space depth map, surface tiles in packet and single-ray mode.
TEST(Threads, TerrainAndFogStagesAgreeOnEveryThreadCount) {
  TerrainTestScene scene = makeTerrainFlythroughScene(257, 20.0);
  auto engine = createEngine(std::move(scene.registry));
  for (LightShafts shafts : {LightShafts::Coarse, LightShafts::Fine}) {
    RenderSettings s;
    s.lightShafts = shafts;
    const Profiler p = sameOnAllThreadCounts(*engine, 14.0, s, shafts == LightShafts::Coarse ? "coarse shafts" : "fine shafts");
    EXPECT_GT(test::counter(p, "shadows/surfaceMapBytes"), 0.0) << "the sun-space depth map was built";
    EXPECT_GT(test::counter(p, "fog/fragments"), 1000.0) << "the fog is in view";
    EXPECT_GT(test::counter(p, "terrain/triangles"), 1000.0);
  }
  RenderSettings single;
  single.rayMode = RayMode::Single;
  sameOnAllThreadCounts(*engine, 6.0, single, "single rays");
}

// Cloud lighting, the octree C-LOD, the projected-tetrahedra raster,
// media shadow maps on a mesh standing in the cloud.
TEST(Threads, CloudStagesAgreeOnEveryThreadCount) {
  for (CloudTestCase c : {CloudTestCase::Inside, CloudTestCase::MeshInside}) {
    CloudTestScene scene = makeCloudTestScene(c);
    auto engine = createEngine(std::move(scene.registry));
    const Profiler p = sameOnAllThreadCounts(*engine, 0.0, {}, cloudTestCaseName(c));
    EXPECT_GT(test::counter(p, "clouds/fragments"), 1000.0) << "the cloud is in view";
    if (c == CloudTestCase::MeshInside) {
      EXPECT_GT(test::counter(p, "shadows/mapsBuilt") + test::counter(p, "shadows/mapsKept"), 0.0)
          << "the cloud's shadow map on the box was made";
    }
  }
}

// Every volume mode whose preparation or sampling runs parallel loops:
// pre-integration tables (exact and fast), gradients (shaded DVR,
// regression), bricks and empty-space codes, MIP, shear-warp, visible
// isosurfaces, the bubble model.
TEST(Threads, VolumeStagesAgreeOnEveryThreadCount) {
  auto grid = std::shared_ptr<const VolumeGrid>(makeSheppLogan(48));
  auto tf = std::make_shared<TransferFunction>(
      transferFunctionPreset("ct-soft-tissue")->rescaled(0, 1, grid->minValue(), grid->maxValue()));
  struct Case {
    const char* name;
    VolumeRenderMode mode;
    Classification classification;
    bool shading;
    GradientEstimator gradient;
  };
  const Case cases[] = {
      {"dvr exact shaded", VolumeRenderMode::Dvr, Classification::PreintegratedExact, true, GradientEstimator::CentralDifferences},
      {"dvr fast regression", VolumeRenderMode::Dvr, Classification::PreintegratedFast, true, GradientEstimator::Regression3},
      {"mip", VolumeRenderMode::Mip, Classification::PreintegratedExact, false, GradientEstimator::CentralDifferences},
      {"shear-warp", VolumeRenderMode::ShearWarp, Classification::PreintegratedExact, false, GradientEstimator::CentralDifferences},
      {"iso-visible", VolumeRenderMode::IsoVisible, Classification::PreintegratedExact, false, GradientEstimator::CentralDifferences},
      {"bubble", VolumeRenderMode::Bubble, Classification::PreintegratedExact, false, GradientEstimator::CentralDifferences},
  };
  for (const Case& c : cases) {
    VolumeActor a;
    a.grid = grid;
    a.transferFunction = tf;
    a.mode = c.mode;
    a.classification = c.classification;
    a.shading = c.shading;
    a.gradient = c.gradient;
    a.tableResolution = 64;
    a.isosurfaces = {Isosurface{0.5f * (grid->minValue() + grid->maxValue())}};
    auto engine = test::volumeScene(a);
    const Profiler p = sameOnAllThreadCounts(*engine, 0.0, {}, c.name);
    const double work = test::counter(p, c.mode == VolumeRenderMode::IsoVisible ? "volumes/previewPixels" : "volumes/samples");
    EXPECT_GT(work, 1000.0) << c.name << ": the volume is in view";
  }
}

// A time-varying actor with its T-Buffer (temporal_buffer.h): frame by
// frame, each frame is one image on 1, 2 and 4 threads, the buffer's
// entries written and read by the render threads (pixels of other tiles
// never touch each other's; the bricks' next changes are computed in
// prepare's own parallel loop). Under TSan the race check of the buffer.
TEST(Threads, ATimeVaryingActorsTBufferAgreesOnEveryThreadCount) {
  // SL2 writes each pixel's span into its entry from the render threads;
  // SL3 reads the bricks' visibility; the fallback is off so that every
  // frame goes through the buffer.
  for (const TemporalLeaping leaping : {TemporalLeaping::Intervals, TemporalLeaping::Runtime}) {
    VolumeActor a;
    a.transferFunction = std::make_shared<TransferFunction>(
        *TransferFunction::create({{0.0, vec3(1.0f)}, {255.0, vec3(1.0f, 0.8f, 0.6f)}}, {{0.0, 0.0}, {60.0, 0.0}, {255.0, 0.9}}));
    a.tableResolution = 64;
    a.shading = true;
    a.shadingGradient = ShadingGradient::LiveCentral;
    a.temporalLeaping = leaping;
    a.temporalFallback = 1.0f;
    ASSERT_TRUE(playSeries(a, *makeFireballSeries(32, 4), 1.0, false));
    auto engine = test::volumeScene(a);
    double reused = 0.0;
    for (int f = 0; f < 4; ++f) {
      // Each thread count renders the frame once; the buffer carries over
      // between them (same view), so later counts reuse what earlier ones cast.
      const Profiler p = sameOnAllThreadCounts(*engine, double(f) + 0.01, {}, "frame " + std::to_string(f));
      reused += test::counter(p, "volumes/tbufferReused");
    }
    EXPECT_GT(reused, 0.0) << "control: the buffer kept pixels";
  }
}

// Two engines render at once, each from its own thread, over assets they
// share (one volume grid, one cloud field): what is shared must be
// immutable or synchronised. Each gives the image it gives alone.
TEST(Threads, EnginesRenderConcurrentlyOverSharedAssets) {
  auto grid = std::shared_ptr<const VolumeGrid>(makeSheppLogan(40));
  auto tf = std::make_shared<TransferFunction>(
      transferFunctionPreset("ct-bone")->rescaled(0, 1, grid->minValue(), grid->maxValue()));
  auto makeVolume = [&] {
    VolumeActor a;
    a.grid = grid;
    a.transferFunction = tf;
    a.shading = true;
    a.tableResolution = 64;
    return test::volumeScene(a);
  };
  auto makeCloud = [] { return createEngine(makeCloudTestScene(CloudTestCase::Outside).registry); };
  std::unique_ptr<Engine> engines[4] = {makeVolume(), makeVolume(), makeCloud(), makeCloud()};
  uint64_t alone[4], together[4];
  for (int i = 0; i < 4; ++i) alone[i] = renderWith(*engines[i], 2, 0.5).digest;
  {
    std::unique_ptr<Engine> fresh[4] = {makeVolume(), makeVolume(), makeCloud(), makeCloud()};
    std::vector<std::thread> threads;
    for (int i = 0; i < 4; ++i)
      threads.emplace_back([&, i] { together[i] = renderWith(*fresh[i], 2, 0.5).digest; });
    for (std::thread& t : threads) t.join();
  }
  for (int i = 0; i < 4; ++i) EXPECT_EQ(together[i], alone[i]) << "engine " << i;
  EXPECT_EQ(alone[0], alone[1]);
  EXPECT_NE(alone[0], alone[2]) << "positive control: the two kinds of scene differ";
}


// A tool thread erodes a live-edited actor at about 1 kHz while frames
// render (erosion.h): the renderer never waits for the tool, and every
// frame shows one state of the edit sequence, the state after a prefix of
// the burrs (checked against a sequential replay). Under TSan (tsan.sh) this
// is also the race check of the edit queue, the grid and the tool's reads
// of it (VolumeEdits::sample).
TEST(Threads, AToolThreadErodesWhileFramesRenderAndEachFrameIsOneState) {
  VolumeActor a;
  a.grid = makeSpherePhantom(40, 0.6f);
  a.transferFunction = std::make_shared<TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}, {1.0, vec3(1.0f)}}, {{0.0, 0.0}, {0.3, 0.0}, {1.0, 0.6}}));
  a.tableResolution = 64;
  makeEditable(a);
  const std::shared_ptr<const VolumeGrid> original = std::make_shared<VolumeGrid>(*a.grid);
  const std::shared_ptr<VolumeEdits> edits = a.edits;
  auto engine = test::volumeScene(a);
  const vec3 e = original->extent();
  std::vector<Burr> burrs;
  for (int i = 0; i < 300; ++i) {
    const float t = float(i) / 299.0f;
    burrs.push_back(Burr{vec3(0.3f * e.x * std::cos(6.0f * t), 0.3f * e.y * std::sin(6.0f * t), (0.3f - 0.3f * t) * e.z),
                         0.06f * e.x, 0.02f * e.x, 0.5f});
  }
  std::atomic<bool> done{false};
  // The tool reads the volume where it cuts (a simulation's contact force)
  // while the frame thread writes it.
  std::vector<float> felt;
  std::thread tool([&] {
    for (const Burr& b : burrs) {
      felt.push_back(edits->sample(b.centre));
      edits->submit(b);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    done = true;
  });
  auto hashOf = [](const VolumeGrid& g) {
    Hasher h;
    for (float v : g.values()) h.add(v);
    return h.value;
  };
  std::vector<std::pair<uint64_t, uint64_t>> frames;  // (burrs applied, grid hash) per frame
  while (!done || edits->pending() > 0) {
    test::renderFrame(*engine, 48, 32, 0.0);
    frames.push_back({edits->applied(), hashOf(*edits->grid())});
  }
  tool.join();
  ASSERT_GE(frames.size(), 2u);
  ASSERT_EQ(felt.size(), burrs.size());
  for (float v : felt) EXPECT_TRUE(v >= original->minValue() && v <= original->maxValue()) << v;
  EXPECT_EQ(edits->sample(burrs[0].centre), edits->grid()->sample(edits->grid()->volumeToIndex(burrs[0].centre)));
  EXPECT_LT(edits->sample(burrs[0].centre), original->sample(original->volumeToIndex(burrs[0].centre)))
      << "it reads the eroded data";
  EXPECT_EQ(frames.back().first, burrs.size());
  // The replay: the grid after the first n burrs, for each frame's n.
  VolumeGrid replay = *original;
  size_t n = 0;
  for (const auto& [applied, hash] : frames) {
    for (; n < applied; ++n) erode(replay, burrs[n], edits->emptyValue());
    EXPECT_EQ(hashOf(replay), hash) << "a frame after " << applied << " burrs is not that state";
  }
}

}  // namespace
}  // namespace nimbus
