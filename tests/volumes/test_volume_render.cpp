// Volume actors rendered through the scene: accelerations against the
// plain path, pre-integration against post-classification, the reference
// integrator, MIP against brute force, isosurfaces against an analytic
// sphere, and compositing with meshes and other media.
#include <gtest/gtest.h>

#include <random>

#include "nimbus/content/phantoms.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/engine/primitives.h"
#include "nimbus/volumes/volume_medium.h"
#include "volume_test_scene.h"

namespace nimbus {
namespace {

std::shared_ptr<TransferFunction> tfFor(const VolumeGrid& g, const std::string& preset = "ct-soft-tissue") {
  return std::make_shared<TransferFunction>(transferFunctionPreset(preset)->rescaled(0, 1, g.minValue(), g.maxValue()));
}

VolumeActor actorFor(std::shared_ptr<const VolumeGrid> grid, const std::string& preset = "ct-soft-tissue") {
  VolumeActor a;
  a.grid = grid;
  a.transferFunction = tfFor(*grid, preset);
  return a;
}

// The skipping tests' positive control: at most this fraction of the
// samples of the plain path. Measured (printed by the tests): 0.61 for DVR
// with empty-space skipping (0.28-0.29 among scattered blobs); for the fast MIP, 0.49 (Shepp-Logan) and 0.56
// (two balls) for MIP (the grey ramp is transparent at its low end: 0.62
// and 0.68 before the MIP skipped that range), 0.35 for LMIP, 0.74 along
// brick borders.
constexpr double kSkippedFraction = 0.9;
// The fast MIP over a transfer function transparent up to a value: at most
// this fraction of the samples it takes when that range has a faint
// opacity. Measured (printed by the test): 0.06 (two balls, the dim one
// transparent), 0.79 (Shepp-Logan).
constexpr double kClearFraction = 0.9;
// DVR's clear steps: at most this fraction of the plain path's table
// lookups. Measured (printed by the test): 0.018, unshaded and
// shaded (1182 of 64669).
constexpr double kClearLookups = 0.1;
// A terminated ray's brick walk: at most this fraction of the bricks the
// walk enters without termination. Measured (printed by the test): 0.400
// (5659 of 14163); the walk that took every brick first, 1.
constexpr double kTerminatedWalk = 0.6;

FrameImage render(VolumeActor a, int size = 64, bool reference = false, Profiler* profile = nullptr) {
  auto engine = test::volumeScene(std::move(a));
  if (reference) engine->registry().context<VolumeRenderOptions>().reference = true;
  return test::renderFrame(*engine, size, size, 0.0, {}, profile);
}

// A random, high-frequency transfer function (paper 001, Fig. 10).
std::shared_ptr<TransferFunction> randomTf(double lo, double hi, uint32_t seed, int points) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<ColorPoint> c;
  std::vector<OpacityPoint> o;
  for (int i = 0; i < points; ++i) {
    const double v = lo + (hi - lo) * (i + 0.5) / points;
    c.push_back({v, vec3(float(u(rng)), float(u(rng)), float(u(rng)))});
    o.push_back({v, u(rng) < 0.5 ? 0.0 : 0.3 * u(rng)});
  }
  return std::make_shared<TransferFunction>(TransferFunction::create(c, o).value());
}

TEST(VolumeRender, EmptySpaceSkippingIsExact) {
  auto grid = makeSheppLogan(48);
  for (auto cls : {Classification::PreintegratedExact, Classification::PostClassified}) {
    for (bool shading : {false, true}) {
      VolumeActor a = actorFor(grid);
      a.classification = cls;
      a.shading = shading;
      a.terminationTransmittance = 0.0f;
      a.emptySpaceSkipping = false;
      Profiler every, some;
      const FrameImage plain = render(a, 64, false, &every);
      a.emptySpaceSkipping = true;
      const FrameImage skipped = render(a, 64, false, &some);
      EXPECT_EQ(imageDigest(plain), imageDigest(skipped)) << "classification " << int(cls) << " shading " << shading;
      // Positive control: the same image from fewer samples.
      const double all = test::counter(every, "volumes/samples"), taken = test::counter(some, "volumes/samples");
      std::printf("empty-space skipping, classification %d shading %d: %.0f of %.0f samples\n", int(cls), int(shading), taken, all);
      EXPECT_GT(all, 0.0);
      EXPECT_LT(taken, kSkippedFraction * all) << "nothing was skipped";
    }
  }
}

// The brick walk among few non-empty bricks: small blobs scattered in a
// grid whose sides differ and are not multiples of the brick, turned so
// that the rays cross bricks along every axis in both directions. A walk
// that reads a wrong brick's flag skips a blob or keeps air; skipping must
// still give the plain path's image bit for bit, and skip most samples.
TEST(VolumeRender, EmptySpaceSkippingIsExactAmongScatteredBlobs) {
  std::shared_ptr<VolumeGrid> grid = *VolumeGrid::create(glm::ivec3(45, 61, 37), vec3(0.01f), VoxelType::Float32, "blobs");
  const glm::ivec3 d = grid->dims();
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<vec4> blobs;  // centre (voxels), radius
  for (int i = 0; i < 14; ++i) blobs.push_back(vec4(u(rng) * float(d.x - 1), u(rng) * float(d.y - 1), u(rng) * float(d.z - 1), 1.5f + 2.5f * u(rng)));
  for (int z = 0; z < d.z; ++z)
    for (int y = 0; y < d.y; ++y)
      for (int x = 0; x < d.x; ++x) {
        float v = 0.0f;
        for (const vec4& b : blobs) v = std::max(v, 1.0f - glm::length(vec3(x, y, z) - vec3(b)) / b.w);
        grid->at(x, y, z) = v;
      }
  grid->finalize();
  VolumeActor a;
  a.grid = grid;
  a.terminationTransmittance = 0.0f;
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{0.0, vec3(0.2f, 0.4f, 1.0f)}, {1.0, vec3(1.0f, 0.7f, 0.3f)}}, {{0.0, 0.0}, {0.05, 0.0}, {0.5, 0.6}, {1.0, 0.9}}));
  int shown = 0;
  for (const vec3& eye : {vec3(1.6f, 1.1f, 1.3f), vec3(-1.4f, -0.9f, -1.5f), vec3(-1.2f, 1.5f, 0.9f)}) {
    auto frame = [&](bool skipping, Profiler& profile) {
      VolumeActor b = a;
      b.emptySpaceSkipping = skipping;
      auto engine = test::volumeScene(std::move(b));
      Registry& r = engine->registry();
      r.view<Camera>().each([&](Entity e, Camera&) { r.get<Transform>(e) = Transform{eye, lookAtRotation(eye, vec3(0)), vec3(1)}; });
      return test::renderFrame(*engine, 64, 64, 0.0, {}, &profile);
    };
    Profiler every, some;
    const FrameImage plain = frame(false, every), skipped = frame(true, some);
    EXPECT_EQ(imageDigest(plain), imageDigest(skipped)) << "eye " << eye.x << " " << eye.y << " " << eye.z;
    for (const vec3& c : plain.color) shown += c.r > 0.3f;  // the blobs show (the sky is 0.2)
    const double all = test::counter(every, "volumes/samples"), taken = test::counter(some, "volumes/samples");
    std::printf("scattered blobs: %.0f of %.0f samples\n", taken, all);
    EXPECT_LT(taken, kSkippedFraction * all) << "nothing was skipped";
  }
  EXPECT_GT(shown, 100);
}

// The kernels' compact copy of integer voxels (compact_voxels.h) gives the
// float grid's image bit for bit, in 8 and 16 bits, for DVR (unshaded and
// shaded) and MIP. The same grid with one voxel off the integers has no
// copy (the positive control: the kernels read the floats there), and its
// image is the same because that voxel lies where the transfer function
// is zero.
TEST(VolumeRender, CompactVoxelsGiveTheFloatGridsImage) {
  for (const float top : {255.0f, 4000.0f}) {
    std::shared_ptr<VolumeGrid> integral = makeSheppLogan(40);
    const float peak = integral->maxValue();
    for (float& v : integral->values()) v = std::round(v / peak * top);
    integral->finalize();
    auto floats = std::make_shared<VolumeGrid>(*integral);
    ASSERT_EQ(floats->values()[0], 0.0f);  // a corner, outside the phantom
    floats->values()[0] = 0.25f;
    floats->finalize();
    for (const VolumeRenderMode mode : {VolumeRenderMode::Dvr, VolumeRenderMode::Mip})
      for (const bool shading : {false, true}) {
        if (mode == VolumeRenderMode::Mip && shading) continue;
        auto image = [&](std::shared_ptr<const VolumeGrid> grid, const std::string& expect) {
          VolumeActor a = actorFor(grid);
          a.transferFunction = tfFor(*integral);  // one TF for both grids
          a.mode = mode;
          a.shading = shading;
          Profiler p;
          const FrameImage im = render(a, 64, false, &p);
          bool built = false;
          for (const std::string& b : p.lastFrame()->builds) built |= b.find(expect) != std::string::npos;
          EXPECT_TRUE(built) << "expected a build of '" << expect << "'";
          return im;
        };
        const std::string bits = top <= 255.0f ? "8-bit copy" : "16-bit copy";
        const FrameImage compact = image(integral, bits);
        const FrameImage plain = image(floats, "no compact copy");
        EXPECT_EQ(imageDigest(compact), imageDigest(plain))
            << bits << ", mode " << int(mode) << ", shading " << shading;
        float spread = 0.0f;  // the volume shows: not one colour
        for (const vec3& c : compact.color) spread = std::max(spread, glm::length(c - compact.color.front()));
        EXPECT_GT(spread, 0.01f);
      }
  }
}

// A grey actor over `grid` with the given opacity points, step 0.5 voxel,
// rendered at 48x48 with the default early termination (`stopped`, counters
// in `on`) and without it (`full`, `off`).
void renderWithAndWithoutTermination(std::shared_ptr<VolumeGrid> grid, const std::vector<OpacityPoint>& opacity,
                                     FrameImage& stopped, Profiler& on, FrameImage& full, Profiler& off) {
  VolumeActor a;
  a.grid = std::move(grid);
  a.transferFunction =
      std::make_shared<TransferFunction>(*TransferFunction::create({{0.0, vec3(0.8f)}, {200.0, vec3(0.8f)}}, opacity));
  a.stepVoxels = 0.5f;
  stopped = render(a, 48, false, &on);
  a.terminationTransmittance = 0.0f;
  full = render(a, 48, false, &off);
}

// Early termination stops the sampling too: an opaque volume's rays stop
// after a few steps, and the kernel, whose chunks of steps grow from 8,
// takes few samples beyond them (in chunks of 64 it took 65 a ray).
TEST(VolumeRender, EarlyTerminationTakesFewSamplesBeyondTheStop) {
  std::shared_ptr<VolumeGrid> grid = *VolumeGrid::create(glm::ivec3(48), vec3(0.2f / 48.0f), VoxelType::UInt8, "opaque");
  for (float& v : grid->values()) v = 200.0f;
  grid->values()[0] = 0.0f;  // a range for the table
  grid->finalize();
  FrameImage stopped, full;
  Profiler on, off;
  renderWithAndWithoutTermination(grid, {{0.0, 0.9}, {200.0, 0.9}}, stopped, on, full, off);
  const double taken = test::counter(on, "volumes/samples"), all = test::counter(off, "volumes/samples");
  const double rays = test::counter(on, "rays/primary"), looked = test::counter(on, "volumes/lookups");
  std::printf("opaque volume: %.0f samples with early termination, %.0f without, %.0f rays, %.0f lookups\n", taken, all,
              rays, looked);
  // Each ray's transmittance falls below 1/512 within 8 steps (opacity 0.9
  // per voxel: 0.32 per half-voxel step), so its first chunk (16 steps, 17
  // samples) is all it takes. Its lookups stop with it: at most the 6 steps
  // whose optical depth (1.15 each) first passes -log(1/512) = 6.24 (3.4 a
  // ray measured; the kernel that looked up its whole first chunk took 8.75).
  EXPECT_LE(taken, 17.0 * rays);
  EXPECT_LE(looked, 6.0 * rays);
  EXPECT_LT(taken, 0.3 * all) << "termination saved no samples";  // 0.24 measured (rays of 38 samples on average)
  EXPECT_LT(test::maxAbs(stopped, full), 0.01);
}

// Empty-space skipping walks the bricks as the march asks for the next
// stretch of non-empty ones, so a ray that terminates in the first does not
// walk those beyond. Two opaque slabs with empty space between, the camera
// in front of the near one: with early termination the rays stop in it.
// Positive control: the walk without termination enters every brick; the
// images agree to the cut (as above).
TEST(VolumeRender, ATerminatedRayWalksNoFurther) {
  std::shared_ptr<VolumeGrid> grid = *VolumeGrid::create(glm::ivec3(96), vec3(0.2f / 96.0f), VoxelType::UInt8, "slabs");
  const glm::ivec3 d = grid->dims();
  for (int z = 0; z < d.z; ++z)
    for (int y = 0; y < d.y; ++y)
      for (int x = 0; x < d.x; ++x) grid->values()[(size_t(z) * d.y + y) * d.x + x] = z >= 88 || z < 4 ? 200.0f : 0.0f;
  grid->finalize();
  FrameImage stopped, full;
  Profiler on, off;
  renderWithAndWithoutTermination(grid, {{0.0, 0.0}, {100.0, 0.0}, {200.0, 0.9}}, stopped, on, full, off);
  const double walked = test::counter(on, "volumes/bricksWalked"), all = test::counter(off, "volumes/bricksWalked");
  std::printf("bricks walked: %.0f with early termination, %.0f without (%.3f)\n", walked, all, walked / all);
  EXPECT_GT(walked, 0.0);
  EXPECT_LT(walked, kTerminatedWalk * all);
  EXPECT_LT(test::maxAbs(stopped, full), 0.01);
}

// Inside the bricks empty-space skipping keeps, the DVR kernel does not
// look up a step whose four pre-integration table corners are zero entries
// (the transfer function is clear over both its samples' cells). A dim
// volume with one bright voxel in each 4^3 brick keeps every brick, so the
// plain path and the skipping one take the same samples; the skipping one
// must give the same image bit for bit from fewer table lookups (the
// positive control), unshaded and shaded.
TEST(VolumeRender, ClearStepsAreNotLookedUp) {
  std::shared_ptr<VolumeGrid> grid = *VolumeGrid::create(glm::ivec3(40), vec3(0.2f / 40.0f), VoxelType::UInt8, "dots");
  const glm::ivec3 d = grid->dims();
  for (int z = 0; z < d.z; ++z)
    for (int y = 0; y < d.y; ++y)
      for (int x = 0; x < d.x; ++x)
        grid->values()[(size_t(z) * d.y + y) * d.x + x] = x % 4 == 1 && y % 4 == 2 && z % 4 == 1 ? 255.0f : 40.0f;
  grid->finalize();
  VolumeActor a;
  a.grid = grid;
  a.transferFunction = std::make_shared<TransferFunction>(
      *TransferFunction::create({{0.0, vec3(0.0f)}, {255.0, vec3(1.0f, 0.8f, 0.6f)}}, {{0.0, 0.0}, {128.0, 0.0}, {255.0, 0.8}}));
  for (const bool shading : {false, true}) {
    a.shading = shading;
    a.emptySpaceSkipping = false;
    Profiler every, some;
    const FrameImage plain = render(a, 64, false, &every);
    a.emptySpaceSkipping = true;
    const FrameImage skipped = render(a, 64, false, &some);
    EXPECT_EQ(imageDigest(plain), imageDigest(skipped)) << "shading " << shading;
    float brightest = 0.0f;  // the dots show
    for (const vec3& c : skipped.color) brightest = std::max(brightest, c.r);
    EXPECT_GT(brightest, 0.05f);
    EXPECT_EQ(test::counter(every, "volumes/samples"), test::counter(some, "volumes/samples")) << "every brick is kept";
    const double all = test::counter(every, "volumes/lookups"), looked = test::counter(some, "volumes/lookups");
    std::printf("clear steps, shading %d: %.0f of %.0f lookups\n", int(shading), looked, all);
    EXPECT_GT(all, 0.0);
    EXPECT_LT(looked, kClearLookups * all) << "no clear step was skipped";
  }
}

TEST(VolumeRender, EarlyTerminationErrorIsBounded) {
  auto grid = makeSheppLogan(48);
  VolumeActor a = actorFor(grid, "ct-bone");
  a.terminationTransmittance = 0.0f;
  const FrameImage full = render(a);
  a.terminationTransmittance = 0.01f;
  const FrameImage cut = render(a);
  // What is dropped is attenuated below 0.01: at most 0.01 x the brightest emission behind.
  EXPECT_LE(test::maxAbs(full, cut), 0.01 * 1.0 + 1e-5);
  EXPECT_NE(imageDigest(full), imageDigest(cut));  // it did terminate somewhere
}

TEST(VolumeRender, HotPathEqualsGeneralPath) {
  // Mixed mode with an isosurface outside the data takes the general loop
  // and must give the DVR hot path's image.
  auto grid = makeSheppLogan(40);
  for (bool shading : {false, true}) {
    VolumeActor a = actorFor(grid);
    a.shading = shading;
    const FrameImage hot = render(a);
    a.mode = VolumeRenderMode::Mixed;
    a.isosurfaces = {{grid->maxValue() + 10.0f, vec3(1), 1.0f}};
    const FrameImage general = render(a);
    EXPECT_LT(test::maxAbs(hot, general), 1e-5) << "shading " << shading;
  }
}

TEST(VolumeRender, PreintegratedWithFewSamplesMatchesPostClassifiedWithMany) {
  // Paper 001's claim, on the 16^3 Marschner-Lobb field with a random,
  // high-frequency TF (the Fig. 10 setting).
  auto grid = makeMarschnerLobb(16);
  auto tf = randomTf(grid->minValue(), grid->maxValue(), 7, 40);
  VolumeActor a;
  a.grid = grid;
  a.transferFunction = tf;
  a.terminationTransmittance = 0.0f;
  const FrameImage reference = render(a, 64, true);
  a.stepVoxels = 1.0f;
  const FrameImage pre = render(a);
  a.classification = Classification::PostClassified;
  const FrameImage post1 = render(a);
  a.stepVoxels = 1.0f / 16.0f;
  const FrameImage post16 = render(a);
  const double ePre = test::rmse(pre, reference), ePost1 = test::rmse(post1, reference),
               ePost16 = test::rmse(post16, reference);
  RecordProperty("rmse_preintegrated_step1", std::to_string(ePre));
  RecordProperty("rmse_post_step1", std::to_string(ePost1));
  RecordProperty("rmse_post_step1_16", std::to_string(ePost16));
  EXPECT_LT(ePre, 0.5 * ePost1) << "pre-integration must beat post-classification at the same step";
  EXPECT_LT(ePost16, ePost1);
  EXPECT_LT(ePre, 2.0 * ePost16 + 2e-3) << "one sample per voxel pre-integrated ~ 16 post-classified";
}

TEST(VolumeRender, ConvergesToTheReferenceAsTheStepShrinks) {
  auto grid = makeSheppLogan(32);
  VolumeActor a = actorFor(grid);
  a.terminationTransmittance = 0.0f;
  const FrameImage reference = render(a, 48, true);
  double previous = 1e9;
  for (float step : {2.0f, 1.0f, 0.5f, 0.25f}) {
    a.stepVoxels = step;
    const double e = test::rmse(render(a, 48), reference);
    EXPECT_LT(e, previous) << "step " << step;
    previous = e;
  }
  EXPECT_LT(previous, 0.01);
}

// A dim ball (0.3) holding a small bright one (1) off its centre: the
// MIP's blocks outside the bright ball stay below the best of the rays that
// cross it.
std::shared_ptr<VolumeGrid> dimAndBrightBalls(int n) {
  std::shared_ptr<VolumeGrid> g = *VolumeGrid::create(glm::ivec3(n), vec3(0.2f / float(n)), VoxelType::Float32, "two balls");
  const vec3 c(0.5f * float(n - 1)), bright = c + vec3(0.15f * float(n));
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const vec3 p(x, y, z);
        const float dim = glm::length(p - c) < 0.45f * float(n) ? 0.3f : 0.0f;
        g->values()[g->index(x, y, z)] = glm::length(p - bright) < 0.12f * float(n) ? 1.0f : dim;
      }
  g->finalize();
  return g;
}

TEST(VolumeRender, FastMipEqualsBruteForce) {
  for (auto [mode, grid] : {std::pair{VolumeRenderMode::Mip, dimAndBrightBalls(48)},
                            std::pair{VolumeRenderMode::Mip, makeSheppLogan(48)},
                            std::pair{VolumeRenderMode::Lmip, makeSheppLogan(48)}}) {
    VolumeActor a = actorFor(grid, "grey-ramp");
    a.mode = mode;
    a.lmipThreshold = 0.3f * grid->maxValue();
    a.emptySpaceSkipping = false;
    Profiler every, some;
    const FrameImage brute = render(a, 64, false, &every);
    a.emptySpaceSkipping = true;
    const FrameImage fast = render(a, 64, false, &some);
    EXPECT_EQ(imageDigest(brute), imageDigest(fast)) << "mode " << int(mode);
    // Positive control: the interval-coded MIP skipped samples.
    const double all = test::counter(every, "volumes/samples"), taken = test::counter(some, "volumes/samples");
    std::printf("fast MIP, mode %d, %s: %.0f of %.0f samples\n", int(mode), grid->source().c_str(), taken, all);
    EXPECT_GT(all, 0.0);
    EXPECT_LT(taken, kSkippedFraction * all) << "nothing was skipped";
  }
}

// The fast MIP bounds each 4^3-cell brick's stretch of ray by the max over
// the brick and one voxel around it (BrickGrid::maxAround), not by its
// neighbours along the ray: the margin covers the lattice points that the
// walk's rounding puts a little past a border. Rays along the borders
// (index planes x, y or z = 4 k) and beside them, through bright voxels
// on border edges and corners over a noisy background, give brute force's
// answers, bit for bit. (One of them, along -y, found that the fast MIP
// dropped a ray's last points where t0 + k dt rounded to t1 before the
// last one.)
TEST(VolumeRender, FastMipIsExactAlongBrickBorders) {
  const int n = 41;
  std::shared_ptr<VolumeGrid> grid = *VolumeGrid::create(glm::ivec3(n), vec3(1.0f / float(n - 1)), VoxelType::Float32, "borders");
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> noise(0.0f, 0.2f);
  for (float& v : grid->values()) v = noise(rng);
  const std::vector<glm::ivec3> bright = {{16, 16, 16}, {24, 8, 30}, {8, 31, 16}, {32, 32, 8}, {17, 24, 24}, {23, 15, 9}};
  for (size_t i = 0; i < bright.size(); ++i) grid->at(bright[i].x, bright[i].y, bright[i].z) = 0.5f + 0.05f * float(i);
  grid->finalize();
  struct Frame {
    std::unique_ptr<Engine> engine;
    FrameDescription frame;
  };
  auto frameFor = [&](bool skipping) {
    VolumeActor a = actorFor(grid, "grey-ramp");
    a.mode = VolumeRenderMode::Mip;
    a.emptySpaceSkipping = skipping;
    Frame f{test::volumeScene(a, 2.2f, false), {}};
    Profiler p;
    f.engine->prepareView(FrameTime{}, 16, 16, p);
    f.frame = f.engine->extract(FrameTime{}, 16, 16, p);
    f.frame.media[0]->prepare(f.frame.camera, nullptr, nullptr);
    return f;
  };
  const Frame brute = frameFor(false), fast = frameFor(true);
  ASSERT_EQ(brute.frame.media.size(), 1u);
  const mat4 world = static_cast<const VolumeMedium&>(*fast.frame.media[0]).data().worldFromIndex;
  const std::vector<vec3> directions = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {-1, 0, 0}, {0, -1, 0}, {0, 0, -1},
                                        {1, 1, 0}, {0, 1, -1}, {1, 0, 1}, {1, 2, 0}, {0, 3, 1}, {2, 0, -1}};
  const std::vector<vec3> offsets = {{0, 0, 0}, {0.5f, 0, 0}, {0, -0.5f, 0}, {0, 0, 1e-4f}, {-1e-4f, 0, 0},
                                     {0, 0.999f, 0}, {0, 0, -0.999f}, {0.3f, 0.3f, 0.3f}};
  // A ray through an index-space point along an index-space direction:
  // brute force's answer against the fast one; returns its segments.
  int rays = 0, differ = 0;
  auto compare = [&](const vec3& point, const vec3& d) {
    const vec3 through = vec3(world * vec4(point, 1.0f));
    const vec3 dir = glm::normalize(mat3(world) * d);
    const PixelRay ray{Ray{through - 2.0f * dir, dir}, 0, 0, true};
    std::vector<MediumSegment> a, f;
    brute.frame.media[0]->segments(ray, 0.0f, 10.0f, a);
    fast.frame.media[0]->segments(ray, 0.0f, 10.0f, f);
    ++rays;
    const bool same = a.size() == f.size() && (a.empty() || (a[0].tNear == f[0].tNear &&
                                                             a[0].opticalDepth == f[0].opticalDepth &&
                                                             a[0].radiance == f[0].radiance));
    if (!same) {
      ++differ;
      std::printf("differs: through (%g %g %g), direction (%g %g %g)\n", point.x, point.y, point.z, d.x, d.y, d.z);
    }
    return a.size();
  };
  for (const glm::ivec3& b : bright)
    for (const vec3& d : directions)
      for (const vec3& o : offsets) EXPECT_EQ(compare(vec3(b) + o, d), 1u);
  // Positive control: the bounds skipped samples on these rays.
  const double all = double(static_cast<const VolumeMedium&>(*brute.frame.media[0]).samplesTaken());
  const double taken = double(static_cast<const VolumeMedium&>(*fast.frame.media[0]).samplesTaken());
  std::printf("fast MIP along brick borders: %d rays, %.0f of %.0f samples\n", rays, taken, all);
  EXPECT_LT(taken, kSkippedFraction * all) << "nothing was skipped";
  // Random rays through the middle, across many borders.
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int i = 0; i < 4000; ++i) {
    const vec3 d = glm::normalize(vec3(u(rng), u(rng), u(rng)));
    compare(vec3(20.0f) + 3.0f * vec3(u(rng), u(rng), u(rng)), d);
  }
  EXPECT_EQ(differ, 0) << "of " << rays << " rays";
}

// A transfer function transparent up to a value: a MIP whose maximum stays
// at or below it shows nothing, so the fast MIP neither looks for such a
// maximum (rays whose blocks all stay there) nor samples such blocks on
// rays that show something. The image is brute force's bit for bit; the
// positive control is the same transfer function with a faint opacity
// below that value, which the fast MIP must search as before.
TEST(VolumeRender, FastMipSkipsWhatTheTransferFunctionHides) {
  auto tfWith = [](double faint) {
    const std::vector<ColorPoint> c = {{0.0, vec3(0.0f)}, {1.0, vec3(1.0f)}};
    const std::vector<OpacityPoint> o = {{0.0, faint}, {0.5, faint}, {1.0, 0.8}};
    return std::make_shared<TransferFunction>(TransferFunction::create(c, o).value());
  };
  // The two balls (the dim one, 0.3, lies below 0.5) and the phantom
  // (rescaled to [0, 1]: its skull shows, its soft tissue does not).
  for (std::shared_ptr<VolumeGrid> grid : {dimAndBrightBalls(48), makeSheppLogan(48)}) {
    const float hi = grid->maxValue();
    for (float& v : grid->values()) v /= hi;
    grid->finalize();
    VolumeActor a;
    a.grid = grid;
    a.mode = VolumeRenderMode::Mip;
    a.transferFunction = tfWith(0.0);
    a.emptySpaceSkipping = false;
    Profiler every, clear, faint;
    const FrameImage brute = render(a, 64, false, &every);
    a.emptySpaceSkipping = true;
    const FrameImage fast = render(a, 64, false, &clear);
    EXPECT_EQ(imageDigest(brute), imageDigest(fast)) << grid->source();
    a.transferFunction = tfWith(1e-3);
    (void)render(a, 64, false, &faint);
    const double all = test::counter(every, "volumes/samples"), taken = test::counter(clear, "volumes/samples"),
                 searched = test::counter(faint, "volumes/samples");
    std::printf("fast MIP over a transparent range, %s: %.0f samples, %.0f with a faint opacity there, %.0f brute force\n",
                grid->source().c_str(), taken, searched, all);
    EXPECT_GT(taken, 0.0) << "the visible maxima are still sampled";
    EXPECT_LT(taken, kClearFraction * searched) << "the transparent range was searched";
  }
}

TEST(VolumeRender, MipShowsTheMaximum) {
  // A sphere phantom's maximum along a ray through the centre is its centre value 1.
  auto grid = makeSpherePhantom(33);
  VolumeActor a = actorFor(grid, "grey-ramp");
  a.mode = VolumeRenderMode::Mip;
  auto engine = test::volumeScene(a, 2.2f, false);
  // Look straight at the centre.
  Transform& cam = engine->registry().get<Transform>(engine->registry().view<Camera>().front());
  cam.position = vec3(0, 0, 2.2f);
  cam.rotation = quat(1, 0, 0, 0);
  Profiler p;
  engine->prepareView(FrameTime{}, 33, 33, p);
  FrameDescription f = engine->extract(FrameTime{}, 33, 33, p);
  ASSERT_EQ(f.media.size(), 1u);
  std::vector<MediumSegment> segs;
  f.media[0]->prepare(f.camera, nullptr, nullptr);
  f.media[0]->segments(PixelRay{Ray{cam.position, vec3(0, 0, -1)}, 16, 16, true}, 0.01f, 100.0f, segs);
  ASSERT_EQ(segs.size(), 1u);
  EXPECT_EQ(segs[0].tNear, segs[0].tFar);                      // a layer
  EXPECT_NEAR(segs[0].tNear, 2.2f, 0.02f);                      // at the centre
  const float alpha = float(a.transferFunction->alpha(grid->maxValue()));
  EXPECT_NEAR(segs[0].radiance.r, alpha * 1.0f, 1e-3f);        // white at the maximum
}

TEST(VolumeRender, IsosurfaceHitsTheAnalyticSphere) {
  auto grid = makeSpherePhantom(65, 0.6f);
  VolumeActor a = actorFor(grid);
  a.mode = VolumeRenderMode::Isosurface;
  a.isosurfaces = {{0.0f, vec3(1), 1.0f}};  // f = 0 on the sphere of radius 0.6 (of the [-1, 1] cube)
  a.stepVoxels = 0.5f;
  auto engine = test::volumeScene(a, 2.2f, false);
  Profiler p;
  engine->prepareView(FrameTime{}, 8, 8, p);
  FrameDescription f = engine->extract(FrameTime{}, 8, 8, p);
  f.media[0]->prepare(f.camera, nullptr, nullptr);
  // The actor is scaled so the grid is 1 m wide: the sphere has radius 0.3 m.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-0.2f, 0.2f);  // |(x, y)| < 0.29: every ray hits
  double worst = 0.0;
  for (int i = 0; i < 200; ++i) {
    const vec3 origin(u(rng), u(rng), 2.0f);
    const vec3 dir(0, 0, -1);
    std::vector<MediumSegment> segs;
    f.media[0]->segments(PixelRay{Ray{origin, dir}, 0, 0, false}, 0.0f, 10.0f, segs);
    ASSERT_GE(segs.size(), 1u);
    const vec3 hit = origin + segs[0].tNear * dir;
    worst = std::max(worst, std::abs(double(glm::length(hit)) - 0.3));
  }
  RecordProperty("max_radius_error_m", std::to_string(worst));
  EXPECT_LT(worst, 0.3 * 2.0 / 64.0 * 0.25) << "within a quarter voxel of the true sphere";
}

TEST(VolumeRender, MeshInsideTheVolumeOccludesWhatIsBehindIt) {
  auto grid = makeSheppLogan(40);
  VolumeActor a = actorFor(grid);
  // A thin, bright medium: what is behind the box must be visible without it.
  a.transferFunction = std::make_shared<TransferFunction>(
      TransferFunction::create({{0.0, {1, 1, 1}}}, {{0.0, 0.0}, {0.01, 0.03}, {1.0, 0.05}}).value());
  auto engine = test::volumeScene(a);
  const FrameImage without = test::renderFrame(*engine, 48, 48, 0.0);
  // A small opaque black box at the centre of the volume.
  Registry& r = engine->registry();
  const Entity box = r.create();
  r.emplace<Transform>(box, Transform{vec3(0), quat(1, 0, 0, 0), vec3(0.2f)});
  r.emplace<Mesh>(box, Mesh{makeBoxMesh(vec4(0, 0, 0, 1))});
  const FrameImage with = test::renderFrame(*engine, 48, 48, 0.0);
  // Against the reference: the volume in front of the box still shows, what is behind it does not.
  r.context<VolumeRenderOptions>().reference = true;
  const FrameImage reference = test::renderFrame(*engine, 48, 48, 0.0);
  EXPECT_LT(test::rmse(with, reference), 0.02);
  EXPECT_GT(test::rmse(with, without), 0.005);  // the box changed the picture
  const size_t centre = 24 * 48 + 24;
  EXPECT_LT(luminance(with.color[centre]), luminance(without.color[centre]));
}

// A frame without surfaces gives every pixel the sky untraced: the same
// bits as tracing the rays past a mesh that none of them hits (a box
// behind the camera). The positive control: that frame traced, this one
// did not.
TEST(VolumeRender, AFrameWithoutSurfacesShowsTheSkyUntraced) {
  auto grid = makeSheppLogan(40);
  auto engine = test::volumeScene(actorFor(grid));
  engine->registry().view<Sky>().each([](Entity, Sky& sky) { sky = Sky{}; });  // a sky that varies with direction
  auto traced = [](const Profiler& p) {
    for (const ProfileEntry& e : p.lastFrame()->entries)
      if (e.name == "render/surfaces/trace") return e.ran;
    return false;
  };
  Profiler alone, behind;
  const FrameImage sky = test::renderFrame(*engine, 48, 48, 0.0, {}, &alone);
  Registry& r = engine->registry();
  const Entity box = r.create();
  r.emplace<Transform>(box, Transform{vec3(0.6f, 0.8f, 4.4f), quat(1, 0, 0, 0), vec3(0.2f)});  // behind the camera
  r.emplace<Mesh>(box, Mesh{makeBoxMesh(vec4(1, 0, 0, 1))});
  const FrameImage missed = test::renderFrame(*engine, 48, 48, 0.0, {}, &behind);
  EXPECT_EQ(imageDigest(sky), imageDigest(missed));
  EXPECT_FALSE(traced(alone));
  EXPECT_TRUE(traced(behind)) << "positive control: the frame with the box traced its rays";
  EXPECT_EQ(test::counter(alone, "rays/primary"), 48.0 * 48.0);
}

TEST(VolumeRender, VolumeInsideAFogBoxMatchesTheReference) {
  auto grid = makeSheppLogan(40);
  VolumeActor a = actorFor(grid);
  auto engine = test::volumeScene(a);
  Registry& r = engine->registry();
  const Entity fog = r.create();
  r.emplace<Transform>(fog, Transform{vec3(0), quat(1, 0, 0, 0), vec3(3.0f)});
  r.emplace<HomogeneousMedium>(fog, HomogeneousMedium{0.4f, vec3(0.05f, 0.06f, 0.08f)});
  const FrameImage image = test::renderFrame(*engine, 48, 48, 0.0);
  r.context<VolumeRenderOptions>().reference = true;
  const FrameImage reference = test::renderFrame(*engine, 48, 48, 0.0);
  // The fog in front attenuates the volume and the fog behind is hidden by it; the
  // overlap is split into homogeneous pieces (medium.h), second order in the step.
  EXPECT_LT(test::rmse(image, reference), 0.01);
  r.destroy(fog);
  const FrameImage clear = test::renderFrame(*engine, 48, 48, 0.0);
  EXPECT_GT(test::rmse(image, clear), 0.01);  // the fog matters
}

TEST(VolumeRender, BubbleModelDarkensSilhouettes) {
  // A ball with a soft shell: the gradient lives only in the shell, so rays
  // grazing the shell cross more of it than rays through the middle.
  const int n = 64;
  auto shell = VolumeGrid::create(glm::ivec3(n), vec3(0.2f / float(n - 1)), VoxelType::Float32, "shell").value();
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const float r = glm::length(vec3(x, y, z) * (2.0f / float(n - 1)) - 1.0f);
        shell->at(x, y, z) = 1.0f - glm::smoothstep(0.55f, 0.65f, r);
      }
  shell->finalize();
  VolumeActor a = actorFor(shell);
  a.mode = VolumeRenderMode::Bubble;
  a.bubbleOpacity = 0.5f;
  a.bubbleIsosurface = false;
  auto engine = test::volumeScene(a, 2.2f, false);
  Profiler p;
  engine->prepareView(FrameTime{}, 8, 8, p);
  FrameDescription f = engine->extract(FrameTime{}, 8, 8, p);
  f.media[0]->prepare(f.camera, nullptr, nullptr);
  auto cast = [&](float x) {
    std::vector<MediumSegment> segs;
    f.media[0]->segments(PixelRay{Ray{vec3(x, 0, 2), vec3(0, 0, -1)}, 0, 0, true}, 0.0f, 10.0f, segs);
    EXPECT_LE(segs.size(), 1u);
    return segs.empty() ? MediumSegment{} : segs[0];
  };
  const MediumSegment centre = cast(0.0f), graze = cast(0.29f), outside = cast(0.45f);
  EXPECT_GT(centre.opticalDepth, 0.0f);
  EXPECT_GT(graze.opticalDepth, 1.5f * centre.opticalDepth) << "the silhouette must be darker";
  EXPECT_EQ(outside.opticalDepth, 0.0f);  // no gradient, no opacity
  EXPECT_EQ(centre.radiance, vec3(0.0f));  // pure absorption: the background times T
  // With the combined model an opaque isosurface stops the ray.
  a.grid = makeSpherePhantom(48, 0.6f);
  a.bubbleIsosurface = true;
  a.isosurfaces = {{0.5f, vec3(1), 1.0f}};
  auto engine2 = test::volumeScene(a, 2.2f, true);
  engine2->prepareView(FrameTime{}, 8, 8, p);
  FrameDescription f2 = engine2->extract(FrameTime{}, 8, 8, p);
  f2.media[0]->prepare(f2.camera, nullptr, nullptr);
  std::vector<MediumSegment> s2;
  f2.media[0]->segments(PixelRay{Ray{vec3(0, 0, 2), vec3(0, 0, -1)}, 0, 0, false}, 0.0f, 10.0f, s2);
  ASSERT_FALSE(s2.empty());
  EXPECT_GT(s2.back().opticalDepth, 10.0f);  // opaque
  EXPECT_NEAR(s2.back().tNear, 2.0f - 0.15f, 0.02f);  // f = 0.5 at half the radius (0.3 m / 2)
}

TEST(VolumeRender, RealMriRenders) {
  const auto ch2 = mricronTemplate("ch2.nii.gz");
  ASSERT_FALSE(ch2.empty()) << "install mricron-data (scripts/setup.sh does)";
  auto grid = loadVolume(ch2);
  ASSERT_TRUE(grid.ok());
  VolumeActor a = actorFor(*grid, "mri-head");
  a.shading = true;
  const FrameImage img = render(a, 48);
  double lum = 0.0;
  for (const vec3& c : img.color) {
    ASSERT_TRUE(std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b));
    lum += luminance(c);
  }
  EXPECT_GT(lum / img.color.size(), 0.1);
  // The head itself, not only the sky, makes the frame: against the same
  // frame with a transfer function that shows nothing, most pixels differ.
  VolumeActor none = a;
  none.transferFunction =
      std::make_shared<TransferFunction>(TransferFunction::create({{0.0, vec3(0.0f)}}, {{0.0, 0.0}}).value());
  const FrameImage sky = render(none, 48);
  size_t covered = 0;
  for (size_t i = 0; i < img.color.size(); ++i) {
    const vec3 d = glm::abs(img.color[i] - sky.color[i]);
    covered += std::max({d.x, d.y, d.z}) > 0.02f;
  }
  std::printf("ch2: %zu of %zu pixels show the head\n", covered, img.color.size());
  EXPECT_GT(covered, size_t(450)) << "measured 527 of 2304";
  // Pre-integration with one sample per voxel against post-classification with 8 per voxel.
  a.shading = false;
  a.terminationTransmittance = 0.0f;
  const FrameImage pre = render(a, 48);
  a.classification = Classification::PostClassified;
  a.stepVoxels = 0.125f;
  const FrameImage post = render(a, 48);
  EXPECT_LT(test::rmse(pre, post), 0.03);
}

}  // namespace
}  // namespace nimbus

namespace nimbus {
namespace {

// Derived data follows an edited grid: bumping its version (VolumeGrid::
// changed()) rebuilds exactly what is derived from the grid (gradients,
// bricks, empty-brick flags) and nothing else (the pre-integration table
// depends only on the transfer function). Positive control: a frame
// without the edit builds nothing.
TEST(VolumeResourcesCache, AnEditedGridRebuildsExactlyItsDerivedData) {
  std::shared_ptr<VolumeGrid> grid = makeSpherePhantom(32);
  VolumeActor a = actorFor(grid);
  a.shading = true;  // gradients too
  auto engine = test::volumeScene(a);
  Renderer renderer;
  auto frame = [&](uint64_t i) {
    Profiler profiler;
    profiler.beginFrame(i, 0.0);
    const FrameTime t{i, 0.0, 0.0};
    engine->update(t, profiler);
    engine->prepareView(t, 32, 32, profiler);
    FrameDescription f = engine->extract(t, 32, 32, profiler);
    FrameImage image;
    EXPECT_TRUE(renderer.render(f, image, profiler).ok());
    profiler.endFrame();
    return std::make_pair(profiler.lastFrame()->builds, image);
  };
  auto count = [](const std::vector<std::string>& builds, const std::string& what) {
    int n = 0;
    for (const std::string& b : builds) n += b.find(what) != std::string::npos;
    return n;
  };
  const auto first = frame(0);
  EXPECT_EQ(count(first.first, "pre-integration table"), 1);
  EXPECT_EQ(count(first.first, "gradients"), 1);
  EXPECT_EQ(count(first.first, "min/max bricks"), 1);
  EXPECT_EQ(count(first.first, "empty-brick flags"), 1);
  EXPECT_EQ(count(first.first, "copy of the voxels"), 1);  // the kernels' look at the voxels (compact_voxels.h)
  EXPECT_TRUE(frame(1).first.empty()) << "nothing changed, nothing built";
  // Edit the grid in place: cut away the half with x below the middle.
  for (int z = 0; z < grid->dims().z; ++z)
    for (int y = 0; y < grid->dims().y; ++y)
      for (int x = 0; x < grid->dims().x / 2; ++x) grid->at(x, y, z) = grid->minValue();
  grid->changed();
  const auto edited = frame(2);
  EXPECT_EQ(count(edited.first, "pre-integration table"), 0);
  EXPECT_EQ(count(edited.first, "gradients"), 1);
  EXPECT_EQ(count(edited.first, "min/max bricks"), 1);
  EXPECT_EQ(count(edited.first, "empty-brick flags"), 1);
  EXPECT_EQ(count(edited.first, "copy of the voxels"), 1);
  EXPECT_EQ(edited.first.size(), 4u);
  EXPECT_GT(test::maxAbs(edited.second, first.second), 0.01) << "the edit shows";
}


// The changes a grid remembers: boxes merge, a whole-grid change or one
// older than the history is unknown (nullopt), the current version has none.
TEST(VolumeGridChanges, ChangedSinceMergesBoxesAndKnowsItsLimits) {
  std::shared_ptr<VolumeGrid> grid = makeSpherePhantom(16);
  const uint64_t v0 = grid->version();
  EXPECT_TRUE(grid->changedSince(v0)->empty());
  grid->changed(GridBox{glm::ivec3(1, 2, 3), glm::ivec3(2, 2, 3)});
  grid->changed(GridBox{glm::ivec3(5, 0, 3), glm::ivec3(6, 1, 20)});  // clipped to the grid
  const std::optional<GridBox> both = grid->changedSince(v0);
  ASSERT_TRUE(both);
  EXPECT_EQ(both->lo, glm::ivec3(1, 0, 3));
  EXPECT_EQ(both->hi, glm::ivec3(6, 2, 15));
  EXPECT_EQ(grid->changedSince(v0 + 1)->lo, glm::ivec3(5, 0, 3));
  EXPECT_FALSE(grid->changedSince(grid->version() + 1)) << "not a version of this grid";
  const uint64_t beforeWhole = grid->version();
  grid->changed();
  EXPECT_FALSE(grid->changedSince(beforeWhole));
  const uint64_t afterWhole = grid->version();
  for (size_t i = 0; i < VolumeGrid::kChangeHistory; ++i) grid->changed(GridBox{glm::ivec3(0), glm::ivec3(0)});
  EXPECT_TRUE(grid->changedSince(afterWhole)) << "exactly the history's length back";
  grid->changed(GridBox{glm::ivec3(0), glm::ivec3(0)});
  EXPECT_FALSE(grid->changedSince(afterWhole)) << "older than the history";
}

// An edit that says which voxels it wrote updates the older version's
// gradients, bricks and empty-brick flags there, copied elsewhere, and the
// frame equals, bit for bit, the frame of a fresh engine given the edited
// grid. Positive control: the counters show the update computed the edit's
// neighbourhood only (a 4^3 edit with the 5^3 regression: 8 x 8 x 7
// gradients at the grid's face, 4 bricks), where a whole-grid change computes every voxel and brick.
TEST(VolumeResourcesCache, AnEditOfFewVoxelsUpdatesOnlyTheDerivedDataItTouches) {
  std::shared_ptr<VolumeGrid> grid = makeSheppLogan(48);
  VolumeActor a = actorFor(grid);
  a.shading = true;
  a.gradient = GradientEstimator::Regression5;
  a.emptySpaceSkipping = true;
  auto engine = test::volumeScene(a);
  Renderer renderer;
  auto frame = [&](Engine& e, uint64_t i) {
    Profiler profiler;
    profiler.beginFrame(i, 0.0);
    const FrameTime t{i, 0.0, 0.0};
    e.update(t, profiler);
    e.prepareView(t, 48, 48, profiler);
    FrameDescription f = e.extract(t, 48, 48, profiler);
    FrameImage image;
    EXPECT_TRUE(renderer.render(f, image, profiler).ok());
    profiler.endFrame();
    return std::make_pair(*profiler.lastFrame(), image);
  };
  auto counter = [](const FrameProfile& f, const std::string& name) {
    for (const ProfileCounter& c : f.counters)
      if (c.name == name) return c.value;
    return 0.0;
  };
  const auto first = frame(*engine, 0);
  const double allBricks = counter(first.first, "volumes/bricks");
  EXPECT_EQ(counter(first.first, "volumes/gradientVoxels"), double(grid->voxelCount()));
  EXPECT_EQ(allBricks, double(6 * 6 * 6));
  EXPECT_EQ(counter(first.first, "volumes/emptyBrickFlags"), allBricks);
  // A small bright block on the camera's side of the phantom.
  const GridBox block{glm::ivec3(22, 22, 43), glm::ivec3(25, 25, 46)};
  for (int z = block.lo.z; z <= block.hi.z; ++z)
    for (int y = block.lo.y; y <= block.hi.y; ++y)
      for (int x = block.lo.x; x <= block.hi.x; ++x) grid->at(x, y, z) = grid->maxValue();
  grid->changed(block);
  const auto edited = frame(*engine, 1);
  // The stencil's reach, 2 voxels, clipped at the face z = 47.
  EXPECT_EQ(counter(edited.first, "volumes/gradientVoxels"), 8.0 * 8.0 * 7.0);
  // Bricks of 8 cells holding voxels 22-25 (bricks 2, 3 on x and y), 43-46 (5 on z).
  EXPECT_EQ(counter(edited.first, "volumes/bricks"), 4.0);
  EXPECT_EQ(counter(edited.first, "volumes/emptyBrickFlags"), 4.0);
  int updates = 0;
  for (const std::string& b : edited.first.builds) updates += b.find(" updated ") != std::string::npos;
  EXPECT_EQ(updates, 3) << "gradients, bricks and flags updated, not rebuilt";
  EXPECT_GT(test::maxAbs(edited.second, first.second), 0.01) << "the edit shows";
  // The same edited grid, new to a fresh engine: everything built from scratch.
  auto fresh = test::volumeScene([&] {
    VolumeActor b = a;
    b.grid = std::make_shared<VolumeGrid>(*grid);
    return b;
  }());
  const auto reference = frame(*fresh, 0);
  EXPECT_EQ(counter(reference.first, "volumes/gradientVoxels"), double(grid->voxelCount()));
  EXPECT_EQ(test::maxAbs(edited.second, reference.second), 0.0) << "updated == rebuilt, bit for bit";
  // A whole-grid change rebuilds.
  grid->changed();
  const auto whole = frame(*engine, 2);
  EXPECT_EQ(counter(whole.first, "volumes/gradientVoxels"), double(grid->voxelCount()));
  EXPECT_EQ(counter(whole.first, "volumes/bricks"), allBricks);
}

// The update itself, against the full computation on the edited grid, and
// the older version's data left as it was while anything else holds it (a
// frame in flight may read it), updated in place once nothing does:
// two edits merged by the cache (one at the grid's corner, where stencils
// clamp), then one voxel alone on brick borders (where a stencil too small,
// or a brick missed, shows). Central differences float and packed: the
// second edit moves the grid's range, so the packed gradients are all
// recomputed at a new scale, still in place.
TEST(VolumeResourcesCache, UpdatedGradientsAndBricksEqualRebuiltOnes) {
  auto values = [](const GradientVolume& g) {  // every voxel's gradient, from either store
    std::vector<vec3> v(size_t(g.dims.x) * size_t(g.dims.y) * size_t(g.dims.z));
    for (size_t i = 0; i < v.size(); ++i) v[i] = g.at(i);
    return v;
  };
  for (const auto& [e, packed] : std::vector<std::pair<GradientEstimator, bool>>{{GradientEstimator::CentralDifferences, false},
                                                                                   {GradientEstimator::CentralDifferences, true},
                                                                                   {GradientEstimator::Regression3, false},
                                                                                   {GradientEstimator::Regression5, false}}) {
    std::shared_ptr<VolumeGrid> grid = makeSheppLogan(40);
    VolumeResources resources;
    Profiler profiler;
    profiler.beginFrame(0, 0.0);
    std::shared_ptr<const GradientVolume> before = resources.gradients(grid, e, packed, profiler);
    EXPECT_EQ(before->packed.empty(), !packed);
    std::shared_ptr<const BrickGrid> bricksBefore = resources.bricks(grid, profiler, 8, true);
    for (int step = 0; step < 2; ++step) {
      const std::vector<vec3> original = values(*before);
      if (step == 0) {
        for (int z = 0; z < 3; ++z)
          for (int y = 0; y < 2; ++y)
            for (int x = 0; x < 5; ++x) grid->at(x, y, z) += 0.3f;
        grid->changed(GridBox{glm::ivec3(0), glm::ivec3(4, 1, 2)});
        grid->at(31, 17, 9) = grid->maxValue();
        grid->changed(GridBox{glm::ivec3(31, 17, 9), glm::ivec3(31, 17, 9)});
      } else {
        // On brick borders (multiples of 8): two bricks per axis hold it.
        // It raises the grid's maximum (finalize), which moves the packed
        // gradients' scale.
        grid->at(24, 16, 8) = grid->maxValue() + 1.0f;
        grid->finalize();
        grid->changed(GridBox{glm::ivec3(24, 16, 8), glm::ivec3(24, 16, 8)});
      }
      const std::shared_ptr<const GradientVolume> after = resources.gradients(grid, e, packed, profiler);
      const std::shared_ptr<const BrickGrid> bricksAfter = resources.bricks(grid, profiler, 8, true);
      const std::shared_ptr<GradientVolume> rebuilt = computeGradients(*grid, e, packed);
      const std::shared_ptr<BrickGrid> bricksRebuilt = buildBricks(*grid, 8, true);
      ASSERT_NE(after, before);
      EXPECT_TRUE(after->gradient == rebuilt->gradient) << int(e) << " step " << step;
      EXPECT_TRUE(after->packed == rebuilt->packed) << int(e) << " step " << step;
      EXPECT_EQ(after->packedScale, rebuilt->packedScale);
      if (packed) {
        EXPECT_EQ(after->packedScale != before->packedScale, step == 1) << "the scale moves with the range";
      }
      EXPECT_TRUE(after->filtered == rebuilt->filtered) << int(e) << " step " << step;
      EXPECT_EQ(after->maxMagnitude, rebuilt->maxMagnitude);
      EXPECT_TRUE(bricksAfter->minValue == bricksRebuilt->minValue);
      EXPECT_TRUE(bricksAfter->maxValue == bricksRebuilt->maxValue);
      ASSERT_FALSE(bricksRebuilt->maxAround.empty());
      EXPECT_TRUE(bricksAfter->maxAround == bricksRebuilt->maxAround) << "the fast MIP's bounds, one voxel wider";
      EXPECT_TRUE(values(*before) == original) << "the older version is not written";
      EXPECT_FALSE(values(*after) == original) << "the edit changed gradients";
      EXPECT_FALSE(bricksAfter->maxValue == bricksBefore->maxValue);
      EXPECT_FALSE(bricksAfter->maxAround == bricksBefore->maxAround);
      before = after;
      bricksBefore = bricksAfter;
    }
    // Nothing but the cache holds the gradients now: updated in place, no copy.
    const GradientVolume* held = before.get();
    before.reset();
    grid->at(3, 30, 11) = grid->minValue();
    grid->changed(GridBox{glm::ivec3(3, 30, 11), glm::ivec3(3, 30, 11)});
    const std::shared_ptr<const GradientVolume> inPlace = resources.gradients(grid, e, packed, profiler);
    EXPECT_EQ(inPlace.get(), held);
    EXPECT_TRUE(values(*inPlace) == values(*computeGradients(*grid, e, packed)));
    profiler.endFrame();
    int updates = 0;
    for (const std::string& b : profiler.lastFrame()->builds) updates += b.find(" updated ") != std::string::npos;
    EXPECT_EQ(updates, 5) << "three updates of gradients, two of bricks, no rebuild";
  }
}

}  // namespace
}  // namespace nimbus
