// Out-of-core series (volumes/series_store.h, paper 003 Sec. 6): a store
// streams exactly the frames the encoding in memory holds, under its
// memory budget, and an actor played from it renders the same bits.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "nimbus/content/phantoms.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/volumes/series_store.h"
#include "volume_test_scene.h"

namespace nimbus {
namespace {

namespace fs = std::filesystem;

fs::path freshFolder(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("nimbus-series-store-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

// An 8-bit series whose changes keep to x < 12 (a tenth of the voxels
// there take a new value each frame; values <= 3 are the empty class),
// over a still background: the octree splits where they are.
std::vector<std::shared_ptr<VolumeGrid>> localSeries(glm::ivec3 dims, int frames, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<int> value(0, 255);
  auto g = VolumeGrid::create(dims, vec3(0.001f), VoxelType::UInt8, "test").value();
  for (float& v : g->values()) v = float(value(rng));
  std::vector<std::shared_ptr<VolumeGrid>> out{std::make_shared<VolumeGrid>(*g)};
  for (int f = 1; f < frames; ++f) {
    for (size_t i = 0; i < g->voxelCount(); ++i)
      if (int(i % size_t(dims.x)) < 12 && u(rng) < 0.1) g->values()[i] = float(value(rng));
    out.push_back(std::make_shared<VolumeGrid>(*g));
  }
  return out;
}

TrleParams emptyClass() {
  TrleParams p;
  p.emptyUpTo = 3.0f;
  return p;
}

template <class Encoder>
auto encodeAll(const std::vector<std::shared_ptr<VolumeGrid>>& frames, Encoder&& encoder) {
  for (const auto& f : frames) EXPECT_TRUE(encoder.add(*f, emptyClass()).ok());
  return encoder.finish();
}

SeriesStoreParams storeParams(const fs::path& folder, double budgetMB) {
  SeriesStoreParams p;
  p.folder = folder;
  p.memoryBudget = uint64_t(budgetMB * 1048576.0);
  p.spanFrames = 5;
  p.blockBytes = 150 << 10;  // a 32^3 octant without changes (128 KiB) stays whole
  p.sourceKey = 7;
  return p;
}

// Stepping forward and jumping anywhere give, voxel for voxel, the frames
// the encoding in memory gives, with the same changed voxels and boxes.
// Controls: the octree split each span into several blocks, and smaller
// ones where the changes are; blocks that a frame does not change were not
// read.
TEST(SeriesStore, StreamsTheFramesOfTheEncodingInMemory) {
  const glm::ivec3 dims(64, 64, 32);
  const auto frames = localSeries(dims, 23, 3);
  const fs::path folder = freshFolder("streams");
  auto memory = encodeAll(frames, SeriesEncoder());
  auto disk = encodeAll(frames, SeriesEncoder(storeParams(folder, 64.0)));
  ASSERT_TRUE(memory.ok() && disk.ok()) << (disk.ok() ? "" : disk.error().format());
  const VolumeSeries& m = **memory;
  const auto& d = static_cast<const StreamedSeries&>(**disk);
  EXPECT_EQ(d.frames(), 23u);
  EXPECT_EQ(d.spans(), 5u) << "spans of 5 frames";
  EXPECT_EQ(d.minValue(), m.minValue());
  EXPECT_EQ(d.maxValue(), m.maxValue());
  EXPECT_EQ(d.nonEmptyBox().lo, m.nonEmptyBox().lo);
  EXPECT_EQ(d.nonEmptyBox().hi, m.nonEmptyBox().hi);
  EXPECT_EQ(d.params().emptyUpTo, m.params().emptyUpTo);

  auto gm = m.decode(0), gd = d.decode(0);
  ASSERT_TRUE(gm && gd);
  EXPECT_TRUE(gm->values() == gd->values()) << "frame 0";
  for (size_t f = 1; f < 23; ++f) {
    std::vector<uint32_t> cm, cd;
    const GridBox bm = m.stepTo(f, *gm, &cm), bd = d.stepTo(f, *gd, &cd);
    std::sort(cd.begin(), cd.end());  // block by block, not in voxel order
    EXPECT_TRUE(cm == cd) << "frame " << f << ": the changed voxels";
    EXPECT_EQ(bm.lo, bd.lo) << "frame " << f;
    EXPECT_EQ(bm.hi, bd.hi) << "frame " << f;
    EXPECT_TRUE(gm->values() == gd->values()) << "frame " << f << ", stepping";
  }
  for (const size_t f : {17u, 3u, 22u, 0u, 10u, 9u, 14u}) {
    m.decode(f, *gm);
    d.decode(f, *gd);
    EXPECT_TRUE(gm->values() == gd->values()) << "frame " << f << ", jumping";
  }
  EXPECT_EQ(d.error(), "");
  // Controls: the grid's four 32^3 octants hold 128 KiB of codes each
  // before their changes: the two away from them (x >= 32) stay whole, the
  // two with them split into their 16^3 cells.
  size_t small = 0, large = 0;
  for (size_t b = 0; b < d.blocks(0); ++b) {
    const GridBox box = d.blockBox(0, b);
    if (box.lo.x >= 32) {
      EXPECT_EQ(box.count(), 32u * 32u * 32u) << "block " << b << ": away from the changes";
      ++large;
    } else {
      EXPECT_EQ(box.count(), 16u * 16u * 16u) << "block " << b << ": in an octant with changes";
      ++small;
    }
  }
  EXPECT_EQ(small, 16u);
  EXPECT_EQ(large, 2u);
  const SeriesStoreStats s = d.stats();
  EXPECT_GT(s.blocksSkipped, 0u) << "blocks without a change at a frame are not read";
  EXPECT_GT(s.reads, 0u);
  fs::remove_all(folder);
}

// The budget bounds what the series holds: with room for 200 KiB (less than
// one pass reads: the first frame's 32^3 blocks alone take 256 KiB each),
// the cache never holds more than the room, and a second pass reads from
// disk again; with room for all of it (the positive control that the cache
// is used), a second pass reads nothing.
TEST(SeriesStore, HoldsNoMoreThanItsBudget) {
  const auto frames = localSeries(glm::ivec3(64, 64, 32), 23, 5);
  const fs::path folder = freshFolder("budget");
  auto made = encodeAll(frames, SeriesEncoder(storeParams(folder, 64.0)));
  ASSERT_TRUE(made.ok());
  const uint64_t disk = static_cast<const StreamedSeries&>(**made).diskBytes();
  auto play = [&](const StreamedSeries& s) {
    auto g = s.decode(0);
    for (size_t f = 1; f < s.frames(); ++f) s.stepTo(f, *g);
    return s.stats();
  };
  for (const bool roomy : {false, true}) {
    const uint64_t index = static_cast<const StreamedSeries&>(**made).indexBytes();
    const uint64_t budget = index + (roomy ? 2 * disk : 200 << 10);
    auto s = StreamedSeries::open(folder, 7, budget);
    ASSERT_TRUE(s.ok()) << s.error().format();
    const SeriesStoreStats first = play(**s);
    const SeriesStoreStats second = play(**s);
    EXPECT_LE(second.peakBytesCached, budget - index);
    EXPECT_LE((*s)->bytesHeld(), budget);
    EXPECT_GT(first.bytesRead, 0u);
    if (roomy) {
      EXPECT_EQ(second.bytesRead, first.bytesRead) << "the second pass came from memory";
      EXPECT_GT(second.cacheHits, first.cacheHits);
    } else {
      EXPECT_GT(second.bytesRead, first.bytesRead + first.bytesRead / 2) << "the second pass streamed again";
      EXPECT_GT(first.peakBytesCached, 0u);
    }
  }
  // An index larger than the budget is refused with both sizes.
  auto tiny = StreamedSeries::open(folder, 7, 16);
  ASSERT_FALSE(tiny.ok());
  EXPECT_NE(tiny.error().format().find("more than the memory budget of 16"), std::string::npos) << tiny.error().format();
  fs::remove_all(folder);
}

// A store of another source, or one whose files do not match its index, is
// refused with the file named; a block removed under a playing store leaves
// the frame as it was and is reported, without a crash.
TEST(SeriesStore, ADamagedStoreIsRefusedAndAFailedReadReported) {
  const auto frames = localSeries(glm::ivec3(40, 20, 20), 8, 9);
  const fs::path folder = freshFolder("damaged");
  auto made = encodeAll(frames, SeriesEncoder(storeParams(folder, 64.0)));
  ASSERT_TRUE(made.ok());
  auto other = StreamedSeries::open(folder, 8, 1 << 20);
  ASSERT_FALSE(other.ok());
  EXPECT_NE(other.error().format().find("another source"), std::string::npos);
  EXPECT_FALSE(StreamedSeries::open(freshFolder("none"), 7, 1 << 20).ok());
  // A garbled index.
  {
    std::fstream f(folder / "index.bin", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(28);  // the magic (16 bytes), the source key (8), dims.x (4): dims.y
    const int32_t bad = -5;
    f.write(reinterpret_cast<const char*>(&bad), 4);
  }
  auto garbled = StreamedSeries::open(folder, 7, 1 << 20);
  ASSERT_FALSE(garbled.ok());
  EXPECT_NE(garbled.error().format().find("index.bin"), std::string::npos) << garbled.error().format();
  made = encodeAll(frames, SeriesEncoder(storeParams(folder, 64.0)));
  ASSERT_TRUE(made.ok()) << "the writer makes the store again over a damaged one";
  // A block cut short.
  const fs::path block = folder / "s00001-b00000.blk";
  ASSERT_TRUE(fs::exists(block));
  fs::resize_file(block, fs::file_size(block) - 8);
  auto cut = StreamedSeries::open(folder, 7, 1 << 20);
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(cut.error().format().find("s00001-b00000.blk"), std::string::npos) << cut.error().format();
  // Removed while playing (the store was open).
  made = encodeAll(frames, SeriesEncoder(storeParams(folder, 64.0)));
  ASSERT_TRUE(made.ok());
  const auto& s = static_cast<const StreamedSeries&>(**made);
  auto g = s.decode(0);
  for (size_t f = 1; f < 5; ++f) s.stepTo(f, *g);
  EXPECT_EQ(s.error(), "");
  for (const fs::directory_entry& e : fs::directory_iterator(folder))
    if (e.path().filename().string().rfind("s00001-", 0) == 0) fs::remove(e.path());
  const std::vector<float> before = g->values();
  s.stepTo(5, *g);
  EXPECT_NE(s.error().find("s00001-b"), std::string::npos) << s.error();
  EXPECT_TRUE(g->values() == before) << "nothing was read: the frame is as it was";
  fs::remove_all(folder);
}

// A Fireball actor: transparent below 60, shaded with live gradients when
// asked, its T-Buffer (fallback off) and batch as asked.
VolumeActor fireballActor(std::shared_ptr<const VolumeSeries> series, bool shaded, bool temporal, bool batch) {
  VolumeActor a;
  a.transferFunction = std::make_shared<TransferFunction>(*TransferFunction::create(
      {{0.0, vec3(1.0f)}, {255.0, vec3(1.0f, 0.7f, 0.4f)}}, {{0.0, 0.0}, {60.0, 0.0}, {150.0, 0.4}, {255.0, 0.9}}));
  a.tableResolution = 64;
  a.shading = shaded;
  a.shadingGradient = ShadingGradient::LiveCentral;
  a.temporalBuffer = temporal;
  a.temporalBatch = batch;
  a.temporalFallback = 1.0f;
  EXPECT_TRUE(playSeries(a, std::move(series), 1.0, false));
  return a;
}

// An actor played from a store renders every frame as the actor played from
// memory, bit for bit, through the T-Buffer (the positive control: it kept
// pixels) and with a budget too small to hold the series (it streamed).
TEST(SeriesStore, AStreamedActorRendersAsTheActorInMemory) {
  const fs::path folder = freshFolder("render");
  SeriesEncoder memoryEncoder, diskEncoder(storeParams(folder, 0.05));
  ASSERT_TRUE(encodeSeriesPhantom("fireball", 40, 9, memoryEncoder).ok());
  ASSERT_TRUE(encodeSeriesPhantom("fireball", 40, 9, diskEncoder).ok());
  auto memory = memoryEncoder.finish(), disk = diskEncoder.finish();
  ASSERT_TRUE(memory.ok() && disk.ok());
  auto inMemory = test::volumeScene(fireballActor(*memory, false, true, false));
  auto streamed = test::volumeScene(fireballActor(*disk, false, true, false));
  double kept = 0.0;
  for (size_t f = 0; f < 9; ++f) {
    Profiler pm, pd;
    const double t = double(f) + 0.01;
    const FrameImage a = test::renderFrame(*inMemory, 48, 32, t, {}, &pm);
    const FrameImage b = test::renderFrame(*streamed, 48, 32, t, {}, &pd);
    EXPECT_TRUE(a.color == b.color) << "frame " << f;
    kept += test::counter(pd, "volumes/tbufferReused");
  }
  EXPECT_GT(kept, 0.0) << "control: the T-Buffer kept pixels of the streamed actor";
  const auto& s = static_cast<const StreamedSeries&>(**disk);
  EXPECT_GT(s.stats().bytesRead, s.memoryBudget()) << "control: the series streamed (it does not fit its budget)";
  EXPECT_LE(s.bytesHeld(), s.memoryBudget());
  EXPECT_EQ(s.error(), "");
  fs::remove_all(folder);
}

// Batch rendering (paper 003's Simul) over a store: each span's changes
// ahead of the frame are read once, and every frame equals casting every
// pixel of the series in memory. Controls: answers were made ahead, and the
// window reads are exactly one per block and frame with changes in each
// span's frames after the one its window was read at (frames 1 and 4;
// frame 0 stores nothing, frame 8 has no frames after it in its span).
TEST(SeriesStore, BatchReadsEachBlockOfASpanOnceAndRendersAsInMemory) {
  const fs::path folder = freshFolder("batch");
  SeriesStoreParams params = storeParams(folder, 64.0);
  params.spanFrames = 4;
  params.blockBytes = 24 << 10;
  SeriesEncoder memoryEncoder, diskEncoder(params);
  ASSERT_TRUE(encodeSeriesPhantom("fireball", 40, 9, memoryEncoder).ok());
  ASSERT_TRUE(encodeSeriesPhantom("fireball", 40, 9, diskEncoder).ok());
  auto memory = memoryEncoder.finish(), disk = diskEncoder.finish();
  ASSERT_TRUE(memory.ok() && disk.ok());
  const auto& store = static_cast<const StreamedSeries&>(**disk);
  ASSERT_GT(store.blocks(0), 1u);
  for (const bool shaded : {false, true}) {
    auto brute = test::volumeScene(fireballActor(*memory, shaded, false, false));
    auto batch = test::volumeScene(fireballActor(*disk, shaded, true, true));
    const uint64_t readsBefore = store.stats().windowReads;
    double ahead = 0.0;
    for (size_t f = 0; f < 9; ++f) {
      Profiler pb, pd;
      const double t = double(f) + 0.01;
      const FrameImage a = test::renderFrame(*brute, 48, 32, t, {}, &pb);
      const FrameImage b = test::renderFrame(*batch, 48, 32, t, {}, &pd);
      EXPECT_TRUE(a.color == b.color) << (shaded ? "shaded, " : "") << "frame " << f;
      ahead += test::counter(pd, "volumes/tbufferAhead");
    }
    EXPECT_GT(ahead, 0.0) << "control: answers were made ahead";
    uint64_t expected = 0;
    for (const auto& [span, after] : {std::pair<size_t, size_t>{0, 1}, {1, 4}})
      for (size_t b = 0; b < store.blocks(span); ++b)
        for (size_t l = after - span * 4 + 1; l < 4; ++l) expected += store.changeCount(span, b, l) > 0;
    EXPECT_GT(expected, 0u);
    EXPECT_EQ(store.stats().windowReads - readsBefore, expected) << "each block's changes of a span read once";
  }
  EXPECT_EQ(store.error(), "");
  fs::remove_all(folder);
}

}  // namespace
}  // namespace nimbus
