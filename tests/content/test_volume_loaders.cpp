// Volume loaders: real data (Debian's mricron-data), round trips through the
// writers, and a table of bad files that must give clear errors.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <functional>
#include <nifti1.h>
#include <zlib.h>

#include "nimbus/content/phantoms.h"
#include "nimbus/content/volume_loaders.h"
#include "nimbus/engine/components.h"
#include "nimbus/engine/log.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/volume_actor.h"
#include "test_support.h"

namespace nimbus {
namespace {

namespace fs = std::filesystem;

TEST(VolumeLoaders, LoadsColin27FromMricronData) {
  const fs::path ch2 = mricronTemplate("ch2.nii.gz");
  ASSERT_FALSE(ch2.empty()) << "the Debian package mricron-data is needed (scripts/setup.sh installs it)";
  auto g = loadVolume(ch2);
  ASSERT_TRUE(g.ok()) << g.error().format();
  EXPECT_EQ((*g)->dims(), glm::ivec3(181, 217, 181));
  EXPECT_EQ((*g)->sourceType(), VoxelType::UInt8);
  EXPECT_NEAR((*g)->spacing().x, 0.001f, 1e-9f);  // 1 mm
  EXPECT_EQ((*g)->minValue(), 0.0f);
  EXPECT_GT((*g)->maxValue(), 100.0f);
  // The centre of the brain is not background.
  EXPECT_GT((*g)->at(90, 108, 90), 20.0f);
  auto better = loadVolume(mricronTemplate("ch2better.nii.gz"));
  ASSERT_TRUE(better.ok()) << better.error().format();
  EXPECT_GT((*better)->dims().x, 100);
  EXPECT_GT((*better)->maxValue(), (*better)->minValue());
}

TEST(VolumeLoaders, NrrdAndRawRoundTrips) {
  auto g = makeSheppLogan(17);
  for (float& v : g->values()) v = std::round(v * 200.0f);  // exact in every type
  const auto dir = test::outputDir("volume_roundtrip");
  for (VoxelType t : {VoxelType::UInt8, VoxelType::UInt16, VoxelType::Int16, VoxelType::Float32}) {
    for (bool gz : {false, true}) {
      const fs::path f = dir / (std::string("v_") + voxelTypeName(t) + (gz ? "_gz" : "") + ".nrrd");
      ASSERT_TRUE(writeNrrd(*g, f, gz, t).ok());
      auto back = loadVolume(f);
      ASSERT_TRUE(back.ok()) << back.error().format();
      EXPECT_EQ((*back)->values(), g->values()) << f;
      EXPECT_NEAR((*back)->spacing().x, g->spacing().x, 1e-7f);
    }
    const fs::path side = dir / (std::string("v_") + voxelTypeName(t) + ".json");
    ASSERT_TRUE(writeRawWithSidecar(*g, side, t).ok());
    auto back = loadVolume(side);
    ASSERT_TRUE(back.ok()) << back.error().format();
    EXPECT_EQ((*back)->values(), g->values());
  }
}

TEST(VolumeLoaders, DetachedNrrdAndBigEndian) {
  const auto dir = test::outputDir("volume_detached");
  const uint16_t be[8] = {0x0100, 0x0200, 0x0300, 0x0400, 0x0500, 0x0600, 0x0700, 0x0800};  // 1..8 big-endian
  {
    std::ofstream raw(dir / "d.raw", std::ios::binary);
    raw.write(reinterpret_cast<const char*>(be), sizeof be);
  }
  test::writeFile(dir / "d.nhdr", "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: raw\n"
                                  "space directions: (2,0,0) (0,2,0) (0,0,3)\ndata file: d.raw\n");
  auto g = loadVolume(dir / "d.nhdr");
  ASSERT_TRUE(g.ok()) << g.error().format();
  EXPECT_EQ((*g)->at(1, 1, 1), 8.0f);
  EXPECT_NEAR((*g)->spacing().z, 0.003f, 1e-9f);
}

TEST(VolumeLoaders, NonFiniteVoxelsAreReportedAndReplaced) {
  auto g = makeSpherePhantom(8);
  g->values()[3] = NAN;
  g->values()[5] = INFINITY;
  const auto dir = test::outputDir("volume_nan");
  ASSERT_TRUE(writeNrrd(*g, dir / "nan.nrrd", false, VoxelType::Float32).ok());
  std::vector<std::string> messages;
  const LogSink previous = setLogSink([&](LogLevel, const std::string& m) { messages.push_back(m); });
  auto back = loadVolume(dir / "nan.nrrd");
  setLogSink(previous);
  ASSERT_TRUE(back.ok());
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_NE(messages[0].find("2 NaN or infinite voxels"), std::string::npos) << messages[0];
  for (float v : (*back)->values()) EXPECT_TRUE(std::isfinite(v));
  EXPECT_EQ((*back)->values()[5], (*back)->maxValue());
}

struct BadFile {
  std::string name;
  std::string contents;
  std::string fragment;
};

TEST(VolumeLoaders, BadFilesGiveClearErrors) {
  const auto dir = test::outputDir("volume_bad");
  std::string gz;
  {
    const std::string payload(1000, 'x');
    uLongf size = compressBound(uLong(payload.size()));
    std::string z(size, '\0');
    compress(reinterpret_cast<Bytef*>(z.data()), &size, reinterpret_cast<const Bytef*>(payload.data()), uLong(payload.size()));
    gz = z.substr(0, size / 2);  // truncated zlib stream
  }
  const std::string head = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 10 10 10\nencoding: raw\n\n";
  const std::vector<BadFile> cases = {
      {"short.nrrd", head + std::string(500, 'a'), "the data is truncated: the header declares 1000 bytes, the file holds 500 bytes"},
      {"gz.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 10 10 10\nencoding: gzip\n\n" + gz, "gzip data is"},
      {"magic.nrrd", "PNG\nhello", "not a NRRD file"},
      {"type.nrrd", "NRRD0004\ntype: block\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n12345678",
       "line 2 (type): unsupported type 'block'"},
      {"enc.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: bzip2\n\n12345678",
       "encoding 'bzip2' is not supported"},
      {"huge.nrrd", "NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 100000\nendian: little\nencoding: raw\n\n",
       "the data is truncated: the header declares 3725290.3 GB, the file holds 0 bytes"},
      {"dim2.nrrd", "NRRD0004\ntype: uchar\ndimension: 2\nsizes: 2 2\nencoding: raw\n\n1234", "need a 3-dimensional volume"},
      {"endian.nrrd", "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n1234567812345678",
       "multi-byte types need 'endian: little'"},
      {"noheader.nrrd", "NRRD0004\ntype: uchar\nsizes: 2 2 2\nencoding: raw\n\n12345678", "missing required field 'dimension'"},
      {"garbage.nii", std::string(400, '\x07'), "not a readable NIfTI-1 file"},
      {"mismatch.json", R"({"file": "mismatch.raw", "dims": [4, 4, 4], "type": "uint16"})", "need 128 bytes, but"},
      {"badtype.json", R"({"file": "mismatch.raw", "dims": [4, 4, 4], "type": "complex"})", "/type: unknown value 'complex'"},
      {"nodims.json", R"({"file": "mismatch.raw", "type": "uint8"})", "missing key 'dims'"},
      {"absurd.json", R"({"file": "mismatch.raw", "dims": [100000, 100000, 1000], "type": "uint8"})", "need 10000000000000 bytes, but"},
      {"format.vol", "x", "unknown volume format"},
  };
  { std::ofstream(dir / "mismatch.raw", std::ios::binary) << std::string(100, 'z'); }
  for (const BadFile& c : cases) {
    test::writeFile(dir / c.name, c.contents);
    auto r = loadVolume(dir / c.name);
    ASSERT_FALSE(r.ok()) << c.name;
    const std::string msg = r.error().format();
    EXPECT_NE(msg.find(c.fragment), std::string::npos) << c.name << ": expected '" << c.fragment << "' in: " << msg;
    EXPECT_NE(msg.find(c.name), std::string::npos) << "the message must name the file: " << msg;
  }
  // A NIfTI file cut short after its header.
  const fs::path ch2 = mricronTemplate("ch2.nii.gz");
  ASSERT_FALSE(ch2.empty());
  {
    gzFile in = gzopen(ch2.c_str(), "rb");
    std::string bytes(400000, '\0');
    const int n = gzread(in, bytes.data(), unsigned(bytes.size()));
    gzclose(in);
    std::ofstream(dir / "cut.nii", std::ios::binary).write(bytes.data(), n);
  }
  auto cut = loadVolume(dir / "cut.nii");
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(cut.error().format().find("cut.nii: voxel data is truncated"), std::string::npos) << cut.error().format();
  EXPECT_FALSE(loadVolume(dir / "missing.nrrd").ok());
}

// ---- orientation: the same anatomy stored RAS, LAS, permuted, qform-flipped
// and LPS loads as one grid and renders as one image.

// An asymmetric "anatomy" in RAS: every voxel distinct, so any flip or
// permutation left undone changes the grid.
constexpr int kR = 12, kA = 10, kS = 8;
float anatomy(int r, int a, int s) {
  const float blob = (r - 8) * (r - 8) + (a - 3) * (a - 3) + (s - 5) * (s - 5) < 10 ? 200.0f : 0.0f;
  return blob + float(r + kR * (a + kA * s)) * 0.1f;
}

// Writes a float32 .nii whose stored voxel (i, j, k) is value(i, j, k).
void writeNifti(const fs::path& file, glm::ivec3 dims, const std::function<float(int, int, int)>& value,
                const std::function<void(nifti_1_header&)>& orient) {
  nifti_1_header h{};
  h.sizeof_hdr = 348;
  h.dim[0] = 3;
  h.dim[1] = short(dims.x), h.dim[2] = short(dims.y), h.dim[3] = short(dims.z);
  h.dim[4] = h.dim[5] = h.dim[6] = h.dim[7] = 1;
  h.datatype = DT_FLOAT32;
  h.bitpix = 32;
  h.pixdim[0] = 1.0f;
  h.pixdim[1] = h.pixdim[2] = h.pixdim[3] = 2.0f;
  h.vox_offset = 352.0f;
  h.xyzt_units = NIFTI_UNITS_MM;
  std::memcpy(h.magic, "n+1", 4);
  orient(h);
  std::vector<float> data;
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) data.push_back(value(i, j, k));
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(&h), sizeof h);
  out.write("\0\0\0\0", 4);
  out.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size() * 4));
}

// An sform whose columns are the stored axes' RAS directions (2 mm steps).
void sform(nifti_1_header& h, glm::ivec3 c0, glm::ivec3 c1, glm::ivec3 c2) {
  h.sform_code = NIFTI_XFORM_MNI_152;
  float* rows[3] = {h.srow_x, h.srow_y, h.srow_z};
  for (int r = 0; r < 3; ++r) {
    rows[r][0] = 2.0f * float(c0[r]), rows[r][1] = 2.0f * float(c1[r]), rows[r][2] = 2.0f * float(c2[r]);
    rows[r][3] = 0.0f;
  }
}

FrameImage renderGrid(std::shared_ptr<VolumeGrid> grid) {
  Registry r;
  const Entity cam = r.create();
  // Looking along +y (anterior) from behind, with x (right) across the image.
  r.emplace<Transform>(cam, Transform{vec3(0.0f, -0.06f, 0.0f), glm::quatLookAt(vec3(0, 1, 0), vec3(0, 0, 1)), vec3(1)});
  r.emplace<Camera>(cam, Camera{45.0f, 0.001f, 10.0f});
  VolumeActor a;
  a.grid = grid;
  a.transferFunction = std::make_shared<TransferFunction>(
      transferFunctionPreset("ct-bone")->rescaled(0.0, 1.0, grid->minValue(), grid->maxValue()));
  r.emplace<VolumeActor>(r.create(), a);
  auto engine = std::make_unique<Engine>(std::move(r));
  registerVolumesSystems(*engine);
  return test::renderFrame(*engine, 32, 32, 0.0);
}

TEST(VolumeLoaders, OrientationIsAppliedSoRasAndLasGiveOneImage) {
  const auto dir = test::outputDir("volume_orientation");
  const glm::ivec3 ras(kR, kA, kS);
  writeNifti(dir / "ras.nii", ras, anatomy, [](nifti_1_header& h) { sform(h, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}); });
  // LAS: stored x runs toward the left.
  writeNifti(dir / "las.nii", ras, [](int i, int j, int k) { return anatomy(kR - 1 - i, j, k); },
             [](nifti_1_header& h) { sform(h, {-1, 0, 0}, {0, 1, 0}, {0, 0, 1}); });
  // Stored axes superior, right, posterior (a permutation and a flip).
  writeNifti(dir / "srp.nii", glm::ivec3(kS, kR, kA), [](int i, int j, int k) { return anatomy(j, kA - 1 - k, i); },
             [](nifti_1_header& h) { sform(h, {0, 0, 1}, {1, 0, 0}, {0, -1, 0}); });
  // A qform only: identity rotation with qfac -1, so stored z runs inferior.
  writeNifti(dir / "qform_rai.nii", ras, [](int i, int j, int k) { return anatomy(i, j, kS - 1 - k); },
             [](nifti_1_header& h) {
               h.qform_code = NIFTI_XFORM_SCANNER_ANAT;
               h.pixdim[0] = -1.0f;
             });
  // NRRD in LPS (DICOM's frame): stored x toward the left, y toward posterior.
  {
    std::ofstream out(dir / "lps.nrrd", std::ios::binary);
    out << "NRRD0004\ntype: float\ndimension: 3\nsizes: " << kR << " " << kA << " " << kS
        << "\nspace: left-posterior-superior\nspace directions: (2,0,0) (0,2,0) (0,0,2)\nendian: little\nencoding: raw\n\n";
    for (int k = 0; k < kS; ++k)
      for (int j = 0; j < kA; ++j)
        for (int i = 0; i < kR; ++i) {
          const float v = anatomy(kR - 1 - i, kA - 1 - j, k);
          out.write(reinterpret_cast<const char*>(&v), 4);
        }
  }
  auto reference = loadVolume(dir / "ras.nii");
  ASSERT_TRUE(reference.ok()) << reference.error().format();
  ASSERT_EQ((*reference)->dims(), ras);
  EXPECT_EQ((*reference)->at(3, 4, 5), anatomy(3, 4, 5));
  const FrameImage expected = renderGrid(*reference);
  for (const char* f : {"las.nii", "srp.nii", "qform_rai.nii", "lps.nrrd"}) {
    auto g = loadVolume(dir / f);
    ASSERT_TRUE(g.ok()) << g.error().format();
    EXPECT_EQ((*g)->dims(), ras) << f;
    EXPECT_EQ((*g)->spacing(), vec3(0.002f)) << f;
    EXPECT_EQ((*g)->values(), (*reference)->values()) << f;
    EXPECT_EQ(renderGrid(*g).color, expected.color) << f;
  }
  // Positive control: the LAS file's voxels as stored give another image,
  // so the comparison above would see an orientation left unapplied.
  auto stored = VolumeGrid::create(ras, vec3(0.002f), VoxelType::Float32, "las as stored");
  ASSERT_TRUE(stored.ok());
  for (int k = 0; k < kS; ++k)
    for (int j = 0; j < kA; ++j)
      for (int i = 0; i < kR; ++i) (*stored)->at(i, j, k) = anatomy(kR - 1 - i, j, k);
  (*stored)->finalize();
  const FrameImage mirrored = renderGrid(*stored);
  size_t differing = 0;
  for (size_t i = 0; i < expected.color.size(); ++i) differing += mirrored.color[i] != expected.color[i];
  EXPECT_GT(differing, expected.color.size() / 20) << "the blob should move across the image";
}

// A 4D NIfTI's volumes are a series' frames (scene "series": {"nifti"}),
// each reoriented as a 3D file of that volume is; read in one pass. A
// file holding fewer volumes than its header says is refused.
TEST(VolumeLoaders, FourDimensionalNiftiVolumesAreASeries) {
  const fs::path dir = test::outputDir("volume_4d");
  const glm::ivec3 dims(kR, kA, kS);
  auto value = [](int i, int j, int k, int f) { return anatomy(kR - 1 - i, j, k) + (i == f + 2 && j == 4 ? 50.0f : 0.0f); };
  auto las = [](nifti_1_header& h) { sform(h, {-1, 0, 0}, {0, 1, 0}, {0, 0, 1}); };
  const int frames = 3;
  for (int f = 0; f < frames; ++f)
    writeNifti(dir / ("f" + std::to_string(f) + ".nii"), dims, [&](int i, int j, int k) { return value(i, j, k, f); }, las);
  // The 4D file: the same header with dim[0] = 4 and dim[4] = frames, the volumes one after the other.
  std::string header = test::readFile(dir / "f0.nii").substr(0, 352);
  nifti_1_header h;
  std::memcpy(&h, header.data(), sizeof h);
  h.dim[0] = 4;
  h.dim[4] = short(frames);
  std::string fourD(reinterpret_cast<const char*>(&h), sizeof h);
  fourD += std::string(4, '\0');
  for (int f = 0; f < frames; ++f) fourD += test::readFile(dir / ("f" + std::to_string(f) + ".nii")).substr(352);
  test::writeFile(dir / "series.nii", fourD);

  int seen = 0;
  Status s = readNiftiVolumes(dir / "series.nii", true, [&](std::shared_ptr<VolumeGrid> g, int index, int count) {
    EXPECT_EQ(count, frames);
    EXPECT_EQ(index, seen++);
    auto one = loadNifti(dir / ("f" + std::to_string(index) + ".nii"));
    EXPECT_TRUE(one.ok());
    if (one.ok()) {
      EXPECT_TRUE(g->values() == (*one)->values()) << "volume " << index << " as its own 3D file";
    }
    return Status(Ok{});
  });
  ASSERT_TRUE(s.ok()) << s.error().format();
  EXPECT_EQ(seen, frames);
  // As a scene's series.
  SeriesSpec spec;
  spec.nifti = "series.nii";
  auto series = openSeriesSource(spec, dir);
  ASSERT_TRUE(series.ok()) << series.error().format();
  ASSERT_EQ((*series)->frames(), size_t(frames));
  for (int f = 0; f < frames; ++f)
    EXPECT_TRUE((*series)->decode(size_t(f))->values() == (*loadNifti(dir / ("f" + std::to_string(f) + ".nii")))->values());
  // Truncated: the header says 4 volumes, the file holds 3.
  h.dim[4] = 4;
  std::memcpy(fourD.data(), &h, sizeof h);
  test::writeFile(dir / "short.nii", fourD);
  spec.nifti = "short.nii";
  auto shortSeries = openSeriesSource(spec, dir);
  ASSERT_FALSE(shortSeries.ok());
  EXPECT_NE(shortSeries.error().format().find("the header declares 4 volumes of 12x10x8 voxels"), std::string::npos)
      << shortSeries.error().format();
  // loadNifti still takes the first volume of a 4D file.
  auto first = loadNifti(dir / "series.nii");
  ASSERT_TRUE(first.ok()) << first.error().format();
  EXPECT_TRUE((*first)->values() == (*loadNifti(dir / "f0.nii"))->values());
}

TEST(VolumeLoaders, MricronTemplatesStoredLasComeOutRas) {
  // jhu189 is stored R2L (LAS) in mricron-data: after loading, its left and
  // right halves are mirrored from the file's order.
  const fs::path jhu = mricronTemplate("jhu189.nii.gz");
  ASSERT_FALSE(jhu.empty());
  std::vector<std::string> log;
  const LogSink previous = setLogSink([&](LogLevel, const std::string& m) { log.push_back(m); });
  auto g = loadVolume(jhu);
  setLogSink(previous);
  ASSERT_TRUE(g.ok()) << g.error().format();
  bool said = false;
  for (const std::string& line : log) said = said || line.find("stored LAS (sform); reoriented to RAS") != std::string::npos;
  EXPECT_TRUE(said) << "the log should say the volume was reoriented";
}

// Presets are mapped onto the 0.5th to 99.5th percentiles: a few outliers no
// longer squeeze the data into the bottom of the transfer function.
TEST(VolumeGrid, RobustRangeIgnoresOutliers) {
  auto g = VolumeGrid::create(glm::ivec3(100, 100, 10), vec3(0.001f), VoxelType::Float32).value();
  for (size_t i = 0; i < g->voxelCount(); ++i) g->values()[i] = float(i % 1000);  // 0..999, 100 of each
  g->values()[1234] = 1e6f;  // one hot voxel
  g->finalize();
  EXPECT_EQ(g->maxValue(), 1e6f);
  const auto [lo, hi] = g->robustRange();
  // Ranks 500 and 99,500 of 100,000: values 5 and 995 (within a value: the
  // histogram is linear within a bin, the data a step per value).
  EXPECT_NEAR(lo, 5.0f, 1.0f);
  EXPECT_NEAR(hi, 995.0f, 1.0f);
  // Constant data keeps its (empty) range rather than inventing one.
  auto flat = VolumeGrid::create(glm::ivec3(4), vec3(0.001f), VoxelType::Float32).value();
  std::fill(flat->values().begin(), flat->values().end(), 7.0f);
  flat->finalize();
  EXPECT_EQ(flat->robustRange(), std::make_pair(7.0f, 7.0f));
}

TEST(VolumeGrid, RobustRangeOfInia19) {
  // inia19 (float) in mricron-data: its maximum is far above its brain.
  const fs::path inia = mricronTemplate("inia19-t1-brain.nii.gz");
  ASSERT_FALSE(inia.empty());
  auto g = loadVolume(inia);
  ASSERT_TRUE(g.ok()) << g.error().format();
  const auto [lo, hi] = (*g)->robustRange();
  std::printf("inia19: values %g to %g, robust range %g to %g\n", (*g)->minValue(), (*g)->maxValue(), lo, hi);
  EXPECT_LT(hi, 0.8f * (*g)->maxValue()) << "outliers above the 99.5th percentile";
  // Positive control: how many voxels reach the top half of each mapping.
  size_t fullHalf = 0, robustHalf = 0;
  const float fullMid = 0.5f * ((*g)->minValue() + (*g)->maxValue()), robustMid = 0.5f * (lo + hi);
  for (float v : (*g)->values()) fullHalf += v > fullMid, robustHalf += v > robustMid;
  std::printf("inia19: voxels in the top half of the transfer function: %zu (min/max) vs %zu (robust)\n", fullHalf, robustHalf);
  EXPECT_GT(robustHalf, 2 * fullHalf);
}

TEST(Phantoms, KnownValues) {
  auto s = makeSpherePhantom(33, 0.5f);
  EXPECT_NEAR(s->at(16, 16, 16), 1.0f, 1e-6f);
  EXPECT_NEAR(s->at(24, 16, 16), 0.0f, 1e-6f);  // x = 0.5: on the sphere
  auto ml = makeMarschnerLobb(41);
  EXPECT_GE(ml->minValue(), 0.0f);
  EXPECT_LE(ml->maxValue(), 1.0f);
  EXPECT_NEAR(marschnerLobb(0, 0, 0), (1.0 + 0.25 * 2.0) / 2.5, 1e-12);
  auto sl = makeSheppLogan(32);
  EXPECT_NEAR(sl->at(0, 0, 0), 0.0f, 1e-6f);  // outside the head
  EXPECT_GT(sl->at(16, 16, 16), 0.0f);
  EXPECT_TRUE(makePhantom("torus", 16).ok());
  EXPECT_FALSE(makePhantom("cube", 16).ok());
  EXPECT_FALSE(makePhantom("sphere", 100000).ok());
}

}  // namespace
}  // namespace nimbus
