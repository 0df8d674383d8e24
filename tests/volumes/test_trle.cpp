// Temporal run-length encoding (trle.h, paper 003): decoding frame f gives
// frame f (empty values by class), the code count and the paper's
// occupancy follow its formulas, lookups agree with the raw series, a
// frame step writes exactly the voxels that change, bad frames are
// refused; a time-varying actor renders each frame as a static actor of
// the decoded frame does, stepping or jumping.
#include <gtest/gtest.h>

#include <climits>
#include <random>
#include <string>
#include <utility>

#include "nimbus/content/phantoms.h"
#include "nimbus/engine/components.h"
#include "nimbus/volumes/trle.h"
#include "volume_test_scene.h"

namespace nimbus {
namespace {

std::shared_ptr<VolumeGrid> gridOf(glm::ivec3 dims, VoxelType type = VoxelType::UInt8) {
  return VolumeGrid::create(dims, vec3(0.001f), type, "test").value();
}

// A random 8-bit series: each voxel (with x below `region`, when given)
// keeps its value or takes a new one with probability `change` per frame;
// values <= 3 are the empty class.
std::vector<std::shared_ptr<VolumeGrid>> randomSeries(glm::ivec3 dims, int frames, double change, uint32_t seed,
                                                      int region = INT32_MAX) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<int> value(0, 255);
  std::vector<std::shared_ptr<VolumeGrid>> out;
  auto g = gridOf(dims);
  for (float& v : g->values()) v = float(value(rng));
  out.push_back(std::make_shared<VolumeGrid>(*g));
  for (int f = 1; f < frames; ++f) {
    for (size_t i = 0; i < g->voxelCount(); ++i)
      if (int(i % size_t(dims.x)) < region && u(rng) < change) g->values()[i] = float(value(rng));
    out.push_back(std::make_shared<VolumeGrid>(*g));
  }
  return out;
}

std::shared_ptr<const TrleSeries> encode(const std::vector<std::shared_ptr<VolumeGrid>>& frames, TrleParams p) {
  TrleSeries::Builder b(*frames[0], p);
  for (size_t f = 1; f < frames.size(); ++f) EXPECT_TRUE(b.append(*frames[f]).ok());
  return b.finish();
}

TEST(Trle, DecodingFrameFGivesFrameFAndTheCountsFollowThePaper) {
  const glm::ivec3 dims(6, 5, 4);
  // 300 frames: more than the paper's 1-byte frame field holds.
  const auto raw = randomSeries(dims, 300, 0.1, 7);
  TrleParams p;
  p.emptyUpTo = 3.0f;
  p.emptyValue = 0.0f;
  const auto s = encode(raw, p);
  ASSERT_EQ(s->frames(), 300u);
  auto canonical = [&](float v) { return v <= 3.0f ? 0.0f : v; };
  uint64_t changes = 0;
  for (size_t f = 0; f < raw.size(); ++f) {
    const auto d = s->decode(f);
    for (size_t v = 0; v < s->voxelCount(); ++v) {
      ASSERT_EQ(d->values()[v], canonical(raw[f]->values()[v])) << "frame " << f << " voxel " << v;
      ASSERT_EQ(s->value(v, f), d->values()[v]);
      if (f > 0 && canonical(raw[f]->values()[v]) != canonical(raw[f - 1]->values()[v])) ++changes;
      // The next change: the first later frame whose value differs.
      size_t next = f + 1;
      while (next < raw.size() && canonical(raw[next]->values()[v]) == canonical(raw[f]->values()[v])) ++next;
      ASSERT_EQ(s->nextChange(v, f), next) << "frame " << f << " voxel " << v;
    }
  }
  // One code per voxel plus one per change; Occ_TRL = sum (1 + codes (b + 1)).
  EXPECT_EQ(s->codes(), s->voxelCount() + changes);
  EXPECT_EQ(s->paperBytes(), s->voxelCount() + s->codes() * 2);
  EXPECT_EQ(s->rawBytes(), s->voxelCount() * 300u);
  EXPECT_NEAR(s->coherence(), double(s->codes()) / (double(s->voxelCount()) * 300.0), 1e-15);
  std::printf("random series, 10 %% change a frame: R_coh %.3f, R_occ %.3f\n", s->coherence(),
              double(s->paperBytes()) / double(s->rawBytes()));
}

// Every voxel changing every frame: the paper's worst case,
// R_occ = (1 + nf (b + 1)) / (nf b), above 2 for bytes.
TEST(Trle, TheWorstCaseTakesThePapersOccupancy) {
  const glm::ivec3 dims(4, 4, 4);
  const int frames = 10;
  std::vector<std::shared_ptr<VolumeGrid>> raw;
  for (int f = 0; f < frames; ++f) {
    auto g = gridOf(dims);
    for (size_t v = 0; v < g->voxelCount(); ++v) g->values()[v] = float(10 + (v + size_t(f)) % 2 * 100);
    raw.push_back(g);
  }
  const auto s = encode(raw, {});
  EXPECT_EQ(s->codes(), s->voxelCount() * frames);
  EXPECT_DOUBLE_EQ(double(s->paperBytes()) / double(s->rawBytes()), (1.0 + frames * 2.0) / (frames * 1.0));
  EXPECT_DOUBLE_EQ(s->coherence(), 1.0);
}

// Values moving among empty ones are one class: one code. Positive
// control: without an empty class the same voxel has a code per change.
TEST(Trle, VariationsAmongEmptyValuesAreIgnored) {
  std::vector<std::shared_ptr<VolumeGrid>> raw;
  for (int f = 0; f < 8; ++f) {
    auto g = gridOf(glm::ivec3(2));
    for (float& v : g->values()) v = float(f % 3);  // 0, 1, 2, 0, ...: all empty under 2
    g->values()[7] = 100.0f;                         // one voxel always solid
    raw.push_back(g);
  }
  TrleParams p;
  p.emptyUpTo = 2.0f;
  const auto withClass = encode(raw, p);
  EXPECT_EQ(withClass->codes(), 8u) << "one code a voxel";
  EXPECT_EQ(withClass->nextChange(0, 0), 8u);
  EXPECT_EQ(withClass->nonEmptyBox().lo, glm::ivec3(1));
  EXPECT_EQ(withClass->nonEmptyBox().hi, glm::ivec3(1)) << "the temporal bounding box: the solid voxel";
  const auto without = encode(raw, {});
  EXPECT_EQ(without->codes(), 7u * 8u + 1u) << "control: every change of the empty voxels is a code";
}

// A step forward writes exactly the voxels whose code starts there.
// Positive control: it writes fewer than a whole decode.
TEST(Trle, AStepWritesExactlyTheVoxelsThatChange) {
  const auto raw = randomSeries(glm::ivec3(8, 8, 8), 12, 0.05, 3);
  const auto s = encode(raw, {});
  auto g = s->decode(0);
  for (size_t f = 1; f < s->frames(); ++f) {
    size_t count = 0;
    s->changesAt(f, count);
    const GridBox box = s->stepTo(f, *g);
    EXPECT_TRUE(g->values() == s->decode(f)->values()) << "frame " << f;
    EXPECT_GT(count, 0u);
    EXPECT_LT(count, s->voxelCount() / 4) << "control: a step writes only the changes";
    EXPECT_FALSE(box.empty());
  }
}

TEST(Trle, FramesOfAnotherShapeAreRefused) {
  TrleSeries::Builder b(*gridOf(glm::ivec3(4)), {});
  const Status size = b.append(*gridOf(glm::ivec3(4, 4, 5)), "f1.nii");
  ASSERT_FALSE(size.ok());
  EXPECT_NE(size.error().format().find("f1.nii: frame 1 is 4x4x5, the series' first frame 4x4x4"), std::string::npos)
      << size.error().format();
  const Status type = b.append(*gridOf(glm::ivec3(4), VoxelType::UInt16), "f1.nii");
  ASSERT_FALSE(type.ok());
  EXPECT_NE(type.error().format().find("holds uint16 voxels, the first frame uint8"), std::string::npos) << type.error().format();
  auto spaced = VolumeGrid::create(glm::ivec3(4), vec3(0.002f), VoxelType::UInt8, "x").value();
  EXPECT_FALSE(b.append(*spaced).ok());
  EXPECT_EQ(b.frames(), 1u) << "nothing appended";
  EXPECT_TRUE(b.append(*gridOf(glm::ivec3(4))).ok());
}

// Paper 003's Fireball: shells freeze from the outside in, so later
// frames change less; the temporal bounding box is the sphere's.
TEST(Trle, FireballFreezesFromTheOutsideIn) {
  const auto s = makeFireballSeries(40, 10);
  ASSERT_TRUE(s.ok()) << s.error().format();
  const TrleSeries& f = **s;
  size_t previous = SIZE_MAX;
  for (size_t t = 1; t < f.frames(); ++t) {
    size_t count = 0;
    f.changesAt(t, count);
    EXPECT_LE(count, previous) << "frame " << t << " changes more than the one before";
    previous = count;
  }
  EXPECT_GT(f.nonEmptyBox().lo.x, 0);
  EXPECT_LT(f.nonEmptyBox().hi.x, 39);
  std::printf("fireball 40^3 x 10: R_coh %.3f, R_occ %.3f (paper, 100^3: 0.52, 0.61)\n", f.coherence(),
              double(f.paperBytes()) / double(f.rawBytes()));
}

// A time-varying actor: at each frame's time it renders as a static actor
// of that decoded frame (same range), whether the frames came one by one
// (the step path) or by a jump; a step writes only the changed voxels.
TEST(Trle, ATimeVaryingActorRendersEachFrameAsTheDecodedFrame) {
  const auto series = makeMovingballSeries(32, 6);
  ASSERT_TRUE(series.ok()) << series.error().format();
  auto actor = [&] {
    VolumeActor a;
    a.transferFunction = std::make_shared<TransferFunction>(
        *TransferFunction::create({{0.0, vec3(1.0f)}, {255.0, vec3(1.0f, 0.8f, 0.6f)}}, {{0.0, 0.0}, {100.0, 0.2}, {255.0, 0.8}}));
    a.tableResolution = 64;
    return a;
  };
  VolumeActor playing = actor();
  ASSERT_TRUE(playSeries(playing, *series, 2.0, false));
  auto engine = test::volumeScene(playing);
  std::vector<FrameImage> frames;
  for (size_t f = 0; f < 6; ++f) {
    Profiler p;
    frames.push_back(test::renderFrame(*engine, 48, 32, 0.5 * double(f) + 0.01, {}, &p));
    if (f > 0) {
      EXPECT_GT(test::counter(p, "volumes/seriesVoxels"), 0.0);
      EXPECT_LT(test::counter(p, "volumes/seriesVoxels"), double((*series)->voxelCount()) / 4.0) << "a step writes the changes";
    }
    VolumeActor still = actor();
    still.grid = (*series)->decode(f);
    still.valueRange = std::make_pair((*series)->minValue(), (*series)->maxValue());
    EXPECT_TRUE(test::renderFrame(*test::volumeScene(still), 48, 32, 0.0).color == frames.back().color) << "frame " << f;
  }
  EXPECT_FALSE(frames[0].color == frames[5].color) << "control: the ball moved";
  // A jump back and one past the end (held at the last frame).
  EXPECT_TRUE(test::renderFrame(*engine, 48, 32, 1.01).color == frames[2].color);
  EXPECT_TRUE(test::renderFrame(*engine, 48, 32, 100.0).color == frames[5].color);
}

// ------------------------------------------------------------------ T-Buffer

struct SeriesOptions {
  bool shaded = false;
  bool temporal = true;
  TemporalLeaping leaping = TemporalLeaping::Runtime;
  float fallback = 1.0f;  // off, unless a test is about it
  bool skipping = true;   // empty-space skipping
  bool batch = false;     // paper 003's Simul
};

// Opacity 0 up to 60: values 4-60 are invisible without being the empty class.
VolumeActor seriesActor(std::shared_ptr<const TrleSeries> series, const SeriesOptions& o) {
  VolumeActor a;
  a.transferFunction = std::make_shared<TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}, {255.0, vec3(1.0f, 0.8f, 0.6f)}}, {{0.0, 0.0}, {60.0, 0.0}, {120.0, 0.3}, {255.0, 0.9}}));
  a.tableResolution = 64;
  a.shading = o.shaded;
  a.shadingGradient = ShadingGradient::LiveCentral;
  a.temporalBuffer = o.temporal;
  a.temporalLeaping = o.leaping;
  a.temporalFallback = o.fallback;
  a.emptySpaceSkipping = o.skipping;
  a.temporalBatch = o.batch;
  EXPECT_TRUE(playSeries(a, std::move(series), 1.0, false));
  return a;
}
VolumeActor seriesActor(std::shared_ptr<const TrleSeries> series, bool shaded, bool temporal) {
  SeriesOptions o;
  o.shaded = shaded;
  o.temporal = temporal;
  return seriesActor(std::move(series), o);
}

size_t changedPixels(const FrameImage& a, const FrameImage& b) {
  size_t n = 0;
  for (size_t i = 0; i < a.color.size(); ++i) n += a.color[i] != b.color[i];
  return n;
}

// An n^3 8-bit series (values <= 3 the empty class) whose voxel at the
// centred position q in [-0.5, 0.5]^3 has value(q, f, hidden) at frame f,
// `hidden` drawing an invisible value (10-50, above the empty class) from
// the seeded generator.
template <class Value>
std::shared_ptr<const TrleSeries> seriesOf(int n, int frames, uint32_t seed, Value value) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> draw(10, 50);
  auto hidden = [&] { return float(draw(rng)); };
  TrleParams p;
  p.emptyUpTo = 3.0f;
  std::vector<std::shared_ptr<VolumeGrid>> out;
  for (int f = 0; f < frames; ++f) {
    auto g = gridOf(glm::ivec3(n));
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) g->at(x, y, z) = value((vec3(x, y, z) + 0.5f) / float(n) - 0.5f, f, hidden);
    out.push_back(g);
  }
  return encode(out, p);
}

// A static visible ball (200) on one side and, on the other, two slabs
// whose voxels move among invisible values every frame, changes nobody
// sees; the last frame shows the lower slab (200).
std::shared_ptr<const TrleSeries> hiddenChangesSeries(int n, int frames) {
  return seriesOf(n, frames, 5, [frames](const vec3& q, int f, auto& hidden) {
    float v = glm::length(q - vec3(-0.22f, 0.0f, 0.0f)) < 0.2f ? 200.0f : 0.0f;
    if (q.x > 0.1f && std::abs(q.y) < 0.3f && std::abs(q.z) < 0.3f) v = f + 1 < frames || q.y > 0.0f ? hidden() : 200.0f;
    return v;
  });
}

// A static visible ball (200) in a background whose voxels move among
// invisible values every frame, as noise under a transfer function's
// threshold does: the ball's samples, their gradients and the segments
// entering it read the noise next to it (the bricks' stencil).
std::shared_ptr<const TrleSeries> noisyBackgroundSeries(int n, int frames) {
  return seriesOf(n, frames, 9, [](const vec3& q, int, auto& hidden) {
    return glm::length(q - vec3(0.05f, -0.03f, 0.02f)) < 0.23f ? 200.0f : hidden();
  });
}

// A still visible slab filling bricks (z 9-15 of 32, inside the brick of
// voxels 8-16) under a layer of invisible noise just outside that brick
// (z 17-18, changing every frame), between it and the camera: the slab's
// brick never changes, the noise's brick is never visible, yet the
// segments entering the slab and their gradients read the noise. Only the
// bricks' stencil (2 voxels, plus a step) makes the slab's pixels recast.
std::shared_ptr<const TrleSeries> noiseBesideStillSlabSeries(int frames) {
  return seriesOf(32, frames, 2, [](const vec3& q, int, auto& hidden) {
    const glm::ivec3 i(q * 32.0f + 15.5f);  // the voxel's index
    if (i.x < 4 || i.x >= 28 || i.y < 4 || i.y >= 28) return 0.0f;
    return i.z >= 9 && i.z <= 15 ? 200.0f : i.z == 17 || i.z == 18 ? hidden() : 0.0f;
  });
}

struct SeriesRun {
  double reused = 0.0, recast = 0.0, bypassed = 0.0, samplesCoherent = 0.0, samplesBrute = 0.0;
  double firstSamples = 0.0;  // frame 1's, the first through the buffer (every pixel cast: frame 0 stored nothing)
  double ahead = 0.0;          // answers made ahead (batch)
  double recastLater = 0.0;    // pixels cast from frame 2 on
  size_t changed = 0;  // pixels whose colour changed from the frame before
};

// Renders every frame through the T-Buffer and casting every pixel, and
// asserts they are equal bit for bit; the counters are summed from the
// second frame on.
SeriesRun runSeries(const std::shared_ptr<const TrleSeries>& series, SeriesOptions o, const std::string& what) {
  auto coherent = test::volumeScene(seriesActor(series, o));
  o.temporal = false;
  auto brute = test::volumeScene(seriesActor(series, o));
  SeriesRun run;
  FrameImage previous;
  for (size_t f = 0; f < series->frames(); ++f) {
    Profiler pc, pb;
    const double t = double(f) + 0.01;
    const FrameImage c = test::renderFrame(*coherent, 48, 32, t, {}, &pc);
    const FrameImage b = test::renderFrame(*brute, 48, 32, t, {}, &pb);
    EXPECT_TRUE(c.color == b.color) << what << ", frame " << f;
    EXPECT_EQ(test::counter(pb, "volumes/tbufferReused"), 0.0);
    if (f == 1) run.firstSamples = test::counter(pc, "volumes/samples");
    if (f > 0) {
      run.reused += test::counter(pc, "volumes/tbufferReused");
      run.recast += test::counter(pc, "volumes/tbufferRecast");
      run.bypassed += test::counter(pc, "volumes/tbufferBypassed");
      run.ahead += test::counter(pc, "volumes/tbufferAhead");
      if (f > 1) run.recastLater += test::counter(pc, "volumes/tbufferRecast");
      run.samplesCoherent += test::counter(pc, "volumes/samples");
      run.samplesBrute += test::counter(pb, "volumes/samples");
      run.changed += changedPixels(b, previous);
    }
    previous = b;
  }
  std::printf("T-Buffer, %s: frames 2-%zu kept %.0f pixels, cast %.0f (%.0f %% of those changed), samples %.0f vs %.0f\n",
              what.c_str(), series->frames(), run.reused, run.recast,
              run.recast > 0 ? 100.0 * double(run.changed) / run.recast : 0.0, run.samplesCoherent, run.samplesBrute);
  return run;
}

const char* leapingName(TemporalLeaping l) {
  return l == TemporalLeaping::Box ? "SL1" : l == TemporalLeaping::Intervals ? "SL2" : "SL3";
}

// The series every coherent path is checked on: the paper's phantoms, the
// lesion, a random series, and three with invisible changes.
std::vector<std::pair<std::string, std::shared_ptr<const TrleSeries>>> coherenceCases() {
  std::vector<std::pair<std::string, std::shared_ptr<const TrleSeries>>> cases;
  cases.push_back({"fireball", *makeFireballSeries(32, 8)});
  cases.push_back({"movingball", *makeMovingballSeries(32, 8)});
  cases.push_back({"lesion", *makeLesionSeries(32, 8)});
  {
    // Random: 5 % of the voxels of the slab x < 6 take a new value each
    // frame (spread over the whole volume, every brick would change every
    // frame and nothing could be kept: the low-coherence case).
    TrleParams p;
    p.emptyUpTo = 3.0f;
    cases.push_back({"random", encode(randomSeries(glm::ivec3(24), 8, 0.05, 11, 6), p)});
  }
  cases.push_back({"hidden", hiddenChangesSeries(32, 6)});
  cases.push_back({"noisy background", noisyBackgroundSeries(32, 6)});
  cases.push_back({"noise beside a still slab", noiseBesideStillSlabSeries(6)});
  return cases;
}

// Paper 003's T-Buffer (temporal_buffer.h): every frame through it equals,
// bit for bit, a render that casts every pixel, on Fireball, Movingball, the lesion, a
// random series, three with invisible changes (next to visible data, which
// its samples' stencils read, in the second and third), shaded and not, with each
// space-leaping strategy; so every pixel it kept holds its colour at that
// frame (the predictor is conservative). Positive control: from the second
// frame on it keeps pixels (counted) and takes fewer samples. Tightness,
// the fraction of recast pixels whose colour changed, is printed.
TEST(TBuffer, EveryFrameEqualsCastingEveryPixel) {
  for (const auto& [name, series] : coherenceCases())
    for (const bool shaded : {false, true})
      for (const TemporalLeaping leaping : {TemporalLeaping::Box, TemporalLeaping::Intervals, TemporalLeaping::Runtime}) {
        SeriesOptions o;
        o.shaded = shaded;
        o.leaping = leaping;
        const std::string what = name + (shaded ? " shaded " : " ") + leapingName(leaping);
        const SeriesRun run = runSeries(series, o, what);
        const bool noisy = name == "noisy background";
        if (noisy && leaping == TemporalLeaping::Box)
          EXPECT_EQ(run.reused, 0.0) << what << ": every brick changes every frame";
        else
          EXPECT_GT(run.reused, 0.0) << what << ": control: pixels were kept";
        // Elsewhere the kept pixels are those that miss what is visible
        // (Movingball's moving ball, the noisy background's ball, the
        // slab): they take no samples anyway (their bricks are empty).
        if (name == "fireball" || name == "random" || name == "hidden") {
          EXPECT_LT(run.samplesCoherent, run.samplesBrute) << what << ": control: fewer samples";
        }
      }
}

// Batch rendering (paper 003's Simul): a pixel cast once computes its
// answers for the rest of the series, reading the series at each predicted
// change; every frame equals casting every pixel bit for bit, on the same
// series, shaded (live gradients) and not, with each strategy. Controls:
// from the second frame through the buffer on, nothing is cast; and the
// answers made ahead are exactly the casts the sequential buffer makes
// from that frame on (same predictions, another order).
TEST(TBuffer, BatchEqualsCastingEveryPixelAndCastsAheadWhatFramesWould) {
  for (const auto& [name, series] : coherenceCases())
    for (const bool shaded : {false, true})
      for (const TemporalLeaping leaping : {TemporalLeaping::Box, TemporalLeaping::Intervals, TemporalLeaping::Runtime}) {
        SeriesOptions o;
        o.shaded = shaded;
        o.leaping = leaping;
        const std::string what = name + (shaded ? " shaded " : " ") + leapingName(leaping);
        const SeriesRun sequential = runSeries(series, o, what + " frame by frame");
        o.batch = true;
        const SeriesRun batch = runSeries(series, o, what + " batch");
        EXPECT_EQ(batch.recastLater, 0.0) << what << ": after its first frame, batch casts nothing";
        EXPECT_GT(batch.ahead, 0.0) << what << ": control: answers were made ahead";
        EXPECT_EQ(batch.ahead, sequential.recastLater) << what << ": the same casts, made ahead";
        EXPECT_EQ(batch.recast, sequential.recast - sequential.recastLater) << what << ": frame 1 casts the same pixels";
      }
}

// What a frame's answers depend on beyond the bricks a ray reads: the
// shading fade's scale. A static actor's is its gradient volume's largest
// magnitude, a whole-frame value; a time-varying actor's is its series'
// value range, fixed. A still, soft blob beside a step edge that sharpens
// every frame (the largest gradient grows while the blob's bricks never
// change): isosurfaces and shaded DVR with precomputed gradients equal
// casting every pixel, with pixels kept. (With the frame's largest
// magnitude as the scale and out of the key, the blob's kept pixels are
// stale: tried, it fails.)
TEST(TBuffer, FrameWideScalesAreInTheKey) {
  std::vector<std::shared_ptr<VolumeGrid>> frames;
  for (int f = 0; f < 6; ++f) {
    auto g = gridOf(glm::ivec3(32));
    for (int z = 0; z < 32; ++z)
      for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) {
          const vec3 q = (vec3(x, y, z) + 0.5f) / 32.0f - 0.5f;
          const float r = glm::length(q - vec3(-0.25f, 0.0f, 0.0f));
          float v = 150.0f * std::exp(-(r / 0.3f) * (r / 0.3f));  // gradients of at most about 12 per voxel
          if (x >= 24 && std::abs(q.y) < 0.3f && std::abs(q.z) < 0.3f) v = x >= 26 ? 80.0f + 30.0f * float(f) : 70.0f;
          g->at(x, y, z) = std::round(v);
        }
    frames.push_back(g);
  }
  TrleParams params;
  params.emptyUpTo = 3.0f;
  const auto series = encode(frames, params);
  for (const VolumeRenderMode mode : {VolumeRenderMode::Isosurface, VolumeRenderMode::Dvr}) {
    auto make = [&](bool temporal) {
      VolumeActor a = seriesActor(series, true, temporal);
      a.mode = mode;
      a.shadingGradient = ShadingGradient::Precomputed;
      a.temporalFallback = 1.0f;
      a.isosurfaces = {Isosurface{180.0f, vec3(0.9f, 0.8f, 0.6f), 1.0f}};
      return test::volumeScene(a);
    };
    auto coherent = make(true), brute = make(false);
    double kept = 0.0;
    for (size_t f = 0; f < series->frames(); ++f) {
      Profiler p;
      const double t = double(f) + 0.01;
      EXPECT_TRUE(test::renderFrame(*coherent, 48, 32, t, {}, &p).color == test::renderFrame(*brute, 48, 32, t).color)
          << (mode == VolumeRenderMode::Dvr ? "shaded DVR" : "isosurface") << ", frame " << f;
      kept += test::counter(p, "volumes/tbufferReused");
    }
    EXPECT_GT(kept, 0.0) << "control";
  }
}

// Only changes someone could see count. The upper slab is never visible:
// outside SL2's spans, so SL2 keeps its pixels while SL1 casts them every
// frame. The lower slab shows at the last frame, so it is in SL2's spans
// and SL2 casts its pixels every frame; SL3 counts no change from nothing
// to nothing, so it keeps them until the frame before the slab shows.
// With empty-space skipping off (the paper's setting), the spans of SL2
// and SL3 leave the never-visible parts of the rays out: fewer samples than
// SL1 on frame 1, where every pixel is cast through the buffer, and the
// same bits.
TEST(TBuffer, OnlyChangesSomeoneCouldSeeCount) {
  const auto series = hiddenChangesSeries(32, 6);
  SeriesRun runs[3], unskipped[3];
  for (const TemporalLeaping leaping : {TemporalLeaping::Box, TemporalLeaping::Intervals, TemporalLeaping::Runtime}) {
    SeriesOptions o;
    o.leaping = leaping;
    runs[int(leaping)] = runSeries(series, o, std::string("hidden ") + leapingName(leaping));
    o.skipping = false;
    unskipped[int(leaping)] = runSeries(series, o, std::string("hidden, no skipping, ") + leapingName(leaping));
  }
  EXPECT_LT(runs[0].reused, runs[1].reused) << "SL1 casts the upper slab's pixels every frame";
  EXPECT_LT(runs[1].reused, runs[2].reused) << "SL3 keeps the lower slab's until it shows";
  EXPECT_LT(runs[2].samplesCoherent, runs[0].samplesCoherent);
  EXPECT_EQ(runs[0].firstSamples, runs[2].firstSamples) << "with skipping, frame 1's casts skip the same empty bricks";
  EXPECT_LT(unskipped[1].firstSamples, 0.9 * unskipped[0].firstSamples) << "SL2's spans cut the upper slab";
  EXPECT_LE(unskipped[2].firstSamples, unskipped[1].firstSamples);
}

// The spans nest (paper 003 Sec. 5.1; digest test 5): SL3's lies inside
// SL2's, which lies inside the ray in the grid (SL1's), for rays in every
// direction at every frame; and SL3's shrinks as Movingball's ball leaves
// bricks behind (positive control: some rays' SL3 span is strictly inside
// their SL2 span by the last frame).
TEST(TBuffer, SpansNest) {
  const auto series = *makeMovingballSeries(40, 10);
  auto emptyBelow = [](float, float hi) { return hi < 60.0f; };  // the transfer function's zero below 60
  TemporalBuffer buffers[3];
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const vec3 centre = vec3(series->dims() - 1) * 0.5f;
  size_t strictly = 0, rays = 0;
  for (size_t f = 0; f < series->frames(); ++f) {
    for (int l = 0; l < 3; ++l) {
      TemporalFrame t;
      t.key = 1;
      t.width = 16;
      t.height = 16;
      t.series = series;
      t.frame = f;
      t.leaping = TemporalLeaping(l);
      t.empty = emptyBelow;
      buffers[l].begin(t);
    }
    std::mt19937 same(7);  // the same rays every frame
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        const vec3 o = centre + 60.0f * glm::normalize(vec3(u(same), u(same), u(same)));
        const vec3 d = glm::normalize(centre + 15.0f * vec3(u(same), u(same), u(same)) - o);
        float ta, tb;
        if (!intersectAabb(Ray{o, d}, Aabb{vec3(0.0f), vec3(series->dims() - 1)}, 0.0f, 1e9f, ta, tb)) continue;
        vec2 s[3];
        for (int l = 0; l < 3; ++l) s[l] = buffers[l].span(x, y, false, 0.0f, 1e9f, o, d, ta, tb);
        EXPECT_EQ(s[0], vec2(ta, tb));
        const bool empty2 = s[1].x > s[1].y, empty3 = s[2].x > s[2].y;
        if (!empty2) {
          EXPECT_TRUE(s[1].x >= ta && s[1].y <= tb) << "SL2 inside SL1";
        }
        if (!empty3) {
          EXPECT_FALSE(empty2) << "SL3 inside SL2";
          EXPECT_TRUE(s[2].x >= s[1].x && s[2].y <= s[1].y) << "SL3 inside SL2, frame " << f;
        }
        if (f + 1 == series->frames()) {
          ++rays;
          if (!empty2 && (empty3 || s[2].x > s[1].x || s[2].y < s[1].y)) ++strictly;
        }
      }
  }
  EXPECT_GT(strictly, 0u) << "control: SL3's span shrank for some rays (of " << rays << ")";
}

// The low-coherence fallback (digest pitfall 1): when nearly every pixel
// the buffer answers is recast, it steps aside (counted) for
// kProbeFrames frames, casting every pixel without lookups or predictions,
// then tries again; the images equal casting every pixel throughout.
// Control: a coherent series never falls back.
TEST(TBuffer, LowCoherenceFallsBackToCastingEveryPixel) {
  TrleParams p;
  p.emptyUpTo = 3.0f;
  const auto spread = encode(randomSeries(glm::ivec3(24), 14, 0.3, 4), p);  // every brick, every frame
  SeriesOptions o;
  o.fallback = 0.9f;
  const SeriesRun low = runSeries(spread, o, "spread random, fallback 0.9");
  // Frame 0 stores nothing, 1 and 2 store, 2 is judged (1 recast all: it
  // had nothing), frames 3-10 cast without the buffer, 11 and 12 store, 12
  // is judged, 13 casts without it.
  EXPECT_EQ(low.bypassed, double(TemporalBuffer::kProbeFrames) + 1.0);
  const SeriesRun coherent = runSeries(*makeMovingballSeries(32, 14), o, "movingball, fallback 0.9");
  EXPECT_EQ(coherent.bypassed, 0.0) << "control";
  EXPECT_GT(coherent.reused, 0.0);
}

// A camera move, a transfer-function change and a jump back in time each
// start the buffer over, and the frames equal casting every pixel
// afterwards. The first frame under a key stores nothing (a view that
// changes every frame pays nothing), so pixels are kept from the third.
TEST(TBuffer, ACameraTransferFunctionSelectionOrTimeChangeStartsOver) {
  const auto series = *makeMovingballSeries(32, 14);
  auto coherent = test::volumeScene(seriesActor(series, true, true));
  auto brute = test::volumeScene(seriesActor(series, true, false));
  auto both = [&](double t, const char* what, bool expectKept, bool expectStored) {
    Profiler p;
    const FrameImage c = test::renderFrame(*coherent, 48, 32, t, {}, &p);
    EXPECT_TRUE(c.color == test::renderFrame(*brute, 48, 32, t).color) << what;
    if (expectKept)
      EXPECT_GT(test::counter(p, "volumes/tbufferReused"), 0.0) << what;
    else
      EXPECT_EQ(test::counter(p, "volumes/tbufferReused"), 0.0) << what;
    if (expectStored)
      EXPECT_GT(test::counter(p, "volumes/tbufferRecast"), 0.0) << what;
    else
      EXPECT_EQ(test::counter(p, "volumes/tbufferRecast"), 0.0) << what;
  };
  both(0.01, "frame 0", false, false);
  both(1.01, "frame 1", false, true);
  both(2.01, "frame 2", true, true);
  for (Engine* e : {coherent.get(), brute.get()})
    e->registry().view<Camera, Transform>().each([](Entity, Camera&, Transform& t) { t.position += vec3(0.01f, 0.0f, 0.0f); });
  both(3.01, "after a camera move", false, false);
  both(4.01, "the frame after", false, true);
  both(5.01, "the second frame after", true, true);
  for (Engine* e : {coherent.get(), brute.get()})
    e->registry().view<VolumeActor>().each([](Entity, VolumeActor& a) {
      a.transferFunction = std::make_shared<TransferFunction>(
          *TransferFunction::create({{0.0, vec3(0.5f)}, {255.0, vec3(1.0f)}}, {{0.0, 0.0}, {100.0, 0.5}, {255.0, 1.0}}));
    });
  both(6.01, "after a transfer-function change", false, false);
  both(7.01, "the frame after", false, true);
  both(8.01, "the second frame after", true, true);
  // A region selection: the half x < 0 of the volume.
  for (Engine* e : {coherent.get(), brute.get()})
    e->registry().view<VolumeActor>().each([](Entity, VolumeActor& a) { a.selectRegion = Aabb{vec3(-1.0f), vec3(0.0f, 1.0f, 1.0f)}; });
  both(9.01, "after a region selection", false, false);
  both(10.01, "the frame after", false, true);
  both(11.01, "the second frame after", true, true);
  // A value selection (paper 003's query) in that region: the ball (200) deselected.
  for (Engine* e : {coherent.get(), brute.get()})
    e->registry().view<VolumeActor>().each([](Entity, VolumeActor& a) { a.selectValues = std::make_pair(0.0f, 150.0f); });
  both(12.01, "after a value selection", false, false);
  both(13.01, "the frame after", false, true);
  both(2.01, "back in time", false, true);  // every entry was made at frame 12 or 13: none holds for frame 2
}

}  // namespace
}  // namespace nimbus
