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

VolumeActor seriesActor(std::shared_ptr<const TrleSeries> series, bool shaded, bool temporal) {
  VolumeActor a;
  a.transferFunction = std::make_shared<TransferFunction>(
      *TransferFunction::create({{0.0, vec3(1.0f)}, {255.0, vec3(1.0f, 0.8f, 0.6f)}}, {{0.0, 0.0}, {60.0, 0.0}, {120.0, 0.3}, {255.0, 0.9}}));
  a.tableResolution = 64;
  a.shading = shaded;
  a.shadingGradient = ShadingGradient::LiveCentral;
  a.temporalBuffer = temporal;
  EXPECT_TRUE(playSeries(a, std::move(series), 1.0, false));
  return a;
}

size_t changedPixels(const FrameImage& a, const FrameImage& b) {
  size_t n = 0;
  for (size_t i = 0; i < a.color.size(); ++i) n += a.color[i] != b.color[i];
  return n;
}

// Paper 003's T-Buffer (temporal_buffer.h): every frame through it equals,
// bit for bit, a render that casts every pixel, on Fireball, Movingball and
// a random series, shaded and not; so every pixel it kept holds its colour
// at that frame (the predictor is conservative). Positive control: from
// the second frame on it keeps pixels (counted) and takes fewer samples.
// Tightness, the fraction of recast pixels whose colour changed, is printed.
TEST(TBuffer, EveryFrameEqualsCastingEveryPixel) {
  std::vector<std::pair<std::string, std::shared_ptr<const TrleSeries>>> cases;
  cases.push_back({"fireball", *makeFireballSeries(32, 8)});
  cases.push_back({"movingball", *makeMovingballSeries(32, 8)});
  {
    // Random: 5 % of the voxels of the slab x < 6 take a new value each
    // frame (spread over the whole volume, every brick would change every
    // frame and nothing could be kept: the low-coherence case).
    TrleParams p;
    p.emptyUpTo = 3.0f;
    cases.push_back({"random", encode(randomSeries(glm::ivec3(24), 8, 0.05, 11, 6), p)});
  }
  for (const auto& [name, series] : cases)
    for (const bool shaded : {false, true}) {
      auto coherent = test::volumeScene(seriesActor(series, shaded, true));
      auto brute = test::volumeScene(seriesActor(series, shaded, false));
      double reused = 0.0, recast = 0.0, samplesCoherent = 0.0, samplesBrute = 0.0;
      size_t changed = 0;
      FrameImage previous;
      for (size_t f = 0; f < series->frames(); ++f) {
        Profiler pc, pb;
        const double t = double(f) + 0.01;
        const FrameImage c = test::renderFrame(*coherent, 48, 32, t, {}, &pc);
        const FrameImage b = test::renderFrame(*brute, 48, 32, t, {}, &pb);
        ASSERT_TRUE(c.color == b.color) << name << (shaded ? " shaded" : "") << ", frame " << f;
        EXPECT_EQ(test::counter(pb, "volumes/tbufferReused"), 0.0);
        if (f > 0) {
          reused += test::counter(pc, "volumes/tbufferReused");
          recast += test::counter(pc, "volumes/tbufferRecast");
          samplesCoherent += test::counter(pc, "volumes/samples");
          samplesBrute += test::counter(pb, "volumes/samples");
          changed += changedPixels(b, previous);
        }
        previous = b;
      }
      EXPECT_GT(reused, 0.0) << name << ": control: pixels were kept";
      // Movingball's kept pixels are the ones its moving ball never crosses,
      // which take no samples anyway (their bricks are empty).
      if (name != "movingball") EXPECT_LT(samplesCoherent, samplesBrute) << name << ": control: fewer samples";
      std::printf("T-Buffer, %s%s: frames 2-%zu kept %.0f pixels, cast %.0f (%.0f %% of those changed), samples %.0f vs %.0f\n",
                  name.c_str(), shaded ? " shaded" : "", series->frames(), reused, recast,
                  recast > 0 ? 100.0 * double(changed) / recast : 0.0, samplesCoherent, samplesBrute);
    }
}

// A camera move, a transfer-function change and a jump back in time each
// start the buffer over (nothing kept that frame) and the frames equal
// casting every pixel afterwards.
TEST(TBuffer, ACameraTransferFunctionOrTimeChangeStartsOver) {
  const auto series = *makeMovingballSeries(32, 8);
  auto coherent = test::volumeScene(seriesActor(series, true, true));
  auto brute = test::volumeScene(seriesActor(series, true, false));
  auto both = [&](double t, const char* what, bool expectKept) {
    Profiler p;
    const FrameImage c = test::renderFrame(*coherent, 48, 32, t, {}, &p);
    EXPECT_TRUE(c.color == test::renderFrame(*brute, 48, 32, t).color) << what;
    if (expectKept)
      EXPECT_GT(test::counter(p, "volumes/tbufferReused"), 0.0) << what;
    else
      EXPECT_EQ(test::counter(p, "volumes/tbufferReused"), 0.0) << what;
  };
  both(0.01, "frame 0", false);
  both(1.01, "frame 1", true);
  for (Engine* e : {coherent.get(), brute.get()})
    e->registry().view<Camera, Transform>().each([](Entity, Camera&, Transform& t) { t.position += vec3(0.01f, 0.0f, 0.0f); });
  both(2.01, "after a camera move", false);
  both(3.01, "the frame after", true);
  for (Engine* e : {coherent.get(), brute.get()})
    e->registry().view<VolumeActor>().each([](Entity, VolumeActor& a) {
      a.transferFunction = std::make_shared<TransferFunction>(
          *TransferFunction::create({{0.0, vec3(0.5f)}, {255.0, vec3(1.0f)}}, {{0.0, 0.0}, {100.0, 0.5}, {255.0, 1.0}}));
    });
  both(4.01, "after a transfer-function change", false);
  both(5.01, "the frame after", true);
  both(2.01, "back in time", false);  // every entry was made at frame 4 or 5: none holds for frame 2
}

}  // namespace
}  // namespace nimbus
