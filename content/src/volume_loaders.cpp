#include "nimbus/content/volume_loaders.h"

#include "nimbus/engine/hash.h"
#include "nimbus/volumes/series_store.h"

#include <nifti1_io.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "nimbus/content/phantoms.h"
#include "nimbus/engine/hash.h"
#include "nimbus/engine/input_file.h"
#include "nimbus/engine/json_reader.h"
#include "nimbus/engine/log.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/volumes/series_store.h"

namespace nimbus {

namespace fs = std::filesystem;

namespace {

size_t bytesOf(VoxelType t) {
  switch (t) {
    case VoxelType::UInt8: return 1;
    case VoxelType::UInt16:
    case VoxelType::Int16: return 2;
    case VoxelType::Float32: return 4;
  }
  return 0;
}

// Converts `count` samples of `bytesPerSample` bytes to float, swapping bytes
// when the file's endianness differs from ours (x86 is little-endian).
template <class T>
void convert(const unsigned char* in, size_t count, bool swap, float* out, double slope = 1.0, double inter = 0.0) {
  for (size_t i = 0; i < count; ++i) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, in + i * sizeof(T), sizeof(T));
    if (swap) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    out[i] = float(double(v) * slope + inter);
  }
}

void reportNonFinite(const VolumeGrid& g, size_t bad, const std::string& file) {
  if (bad)
    logWarning(file + ": " + std::to_string(bad) + " NaN or infinite voxels replaced by the data's finite bounds [" +
               std::to_string(g.minValue()) + ", " + std::to_string(g.maxValue()) + "]");
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

Result<std::vector<unsigned char>> gunzip(const std::vector<unsigned char>& in, size_t expected, const std::string& file) {
  std::vector<unsigned char> out(expected);
  z_stream z{};
  if (inflateInit2(&z, 15 + 32) != Z_OK) return Error(file, "", "cannot initialise zlib");
  z.next_in = const_cast<unsigned char*>(in.data());
  z.avail_in = unsigned(in.size());
  z.next_out = out.data();
  z.avail_out = unsigned(out.size());
  const int rc = inflate(&z, Z_FINISH);
  const size_t produced = out.size() - z.avail_out;
  inflateEnd(&z);
  if (rc != Z_STREAM_END && !(rc == Z_BUF_ERROR && produced == expected) && !(rc == Z_OK && produced == expected)) {
    if (produced < expected)
      return Error(file, "data", "gzip data is truncated or corrupt: " + std::to_string(produced) + " of " +
                                     std::to_string(expected) + " bytes");
    return Error(file, "data", std::string("gzip data is corrupt (zlib: ") + (z.msg ? z.msg : std::to_string(rc)) + ")");
  }
  return out;
}

Result<std::vector<unsigned char>> readBytes(const fs::path& file, uint64_t offset, uint64_t count, const std::string& what) {
  std::error_code ec;
  const uint64_t size = fs::file_size(file, ec);
  if (ec) return Error(file.string(), "", "no such file");
  if (count != UINT64_MAX && offset + count > size)
    return Error(file.string(), what,
                 "file is too short: needs " + std::to_string(offset + count) + " bytes for the given dimensions and type, has " +
                     std::to_string(size));
  if (count == UINT64_MAX) count = size > offset ? size - offset : 0;
  std::ifstream in(file, std::ios::binary);
  in.seekg(std::streamoff(offset));
  std::vector<unsigned char> data(count);
  in.read(reinterpret_cast<char*>(data.data()), std::streamsize(count));
  if (uint64_t(in.gcount()) != count) return Error(file.string(), what, "read error");
  return data;
}

}  // namespace

// ---------------------------------------------------------------- orientation

// Every loader hands out grids in one anatomical frame, RAS: index x runs
// toward the subject's right, y toward anterior, z toward superior (what
// NIfTI's world space and 3D Slicer's RAS mean). A file stored otherwise
// (LAS, LPS, a permutation) is reordered on load, so the same anatomy gives
// the same grid, and the same image, however it was written.
//
// `toRas[o]` is the stored axis that runs along RAS axis o, backwards when
// `flip[o]`. Oblique orientations are snapped to the nearest axes (what
// nifti_mat44_to_orientation does) with a warning saying how far off.
struct Orientation {
  int stored[3] = {0, 1, 2};
  bool flip[3] = {false, false, false};
  float obliqueDegrees = 0.0f;

  bool identity() const {
    return stored[0] == 0 && stored[1] == 1 && stored[2] == 2 && !flip[0] && !flip[1] && !flip[2];
  }
  // The stored axes' directions as radiologists write them: "LAS" = stored
  // x runs toward the left, y anterior, z superior.
  std::string code() const {
    std::string c(3, '?');
    for (int o = 0; o < 3; ++o) c[size_t(stored[o])] = (flip[o] ? "LPI" : "RAS")[o];
    return c;
  }
};

// From the directions (in RAS, any length) of the stored axes, or nullopt
// when they are degenerate (zero, non-finite, or two along one axis).
std::optional<Orientation> orientationOf(const std::array<glm::dvec3, 3>& axes) {
  Orientation o;
  bool usedStored[3] = {false, false, false}, usedRas[3] = {false, false, false};
  double worstCos = 1.0;
  for (int pick = 0; pick < 3; ++pick) {  // greedy: the largest remaining component first
    int bs = -1, br = -1;
    double best = 0.0;
    for (int s = 0; s < 3; ++s) {
      const double len = glm::length(axes[size_t(s)]);
      if (!(len > 0.0) || !std::isfinite(len)) return std::nullopt;
      for (int r = 0; r < 3; ++r) {
        const double c = std::abs(axes[size_t(s)][r]) / len;
        if (!usedStored[s] && !usedRas[r] && c > best) best = c, bs = s, br = r;
      }
    }
    if (bs < 0 || !(best > 1e-6)) return std::nullopt;
    usedStored[bs] = usedRas[br] = true;
    o.stored[br] = bs;
    o.flip[br] = axes[size_t(bs)][br] < 0.0;
    worstCos = std::min(worstCos, best);
  }
  o.obliqueDegrees = float(glm::degrees(std::acos(std::clamp(worstCos, 0.0, 1.0))));
  return o;
}

// The grid in RAS order (the same grid when it already is), with the
// spacing permuted alike. Logs what was done (unless `quiet`: the later
// volumes of a 4D file), so a reorientation is never silent.
Result<std::shared_ptr<VolumeGrid>> reorientToRas(std::shared_ptr<VolumeGrid> in, const Orientation& o,
                                                   const std::string& from, bool quiet = false) {
  const std::string& name = in->source();
  if (o.obliqueDegrees > 0.5f && !quiet)
    logWarning(name + ": the " + from + " orientation is oblique (up to " + std::to_string(int(std::lround(o.obliqueDegrees))) +
               " degrees off the axes); shown axis-aligned as " + o.code());
  if (o.identity()) return in;
  const glm::ivec3 d = in->dims();
  glm::ivec3 dims;
  vec3 spacing;
  for (int a = 0; a < 3; ++a) {
    dims[a] = d[o.stored[a]];
    spacing[a] = in->spacing()[o.stored[a]];
  }
  auto out = VolumeGrid::create(dims, spacing, in->sourceType(), name);
  if (!out) return out.error();
  // Walk the output in memory order; each output axis steps the input by
  // +-stride of the stored axis it came from.
  const int64_t stride[3] = {1, int64_t(d.x), int64_t(d.x) * int64_t(d.y)};
  int64_t step[3], start = 0;
  for (int a = 0; a < 3; ++a) {
    step[a] = o.flip[a] ? -stride[o.stored[a]] : stride[o.stored[a]];
    if (o.flip[a]) start += int64_t(d[o.stored[a]] - 1) * stride[o.stored[a]];
  }
  const float* src = in->values().data();
  float* dst = (*out)->values().data();
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y) {
      const float* s = src + start + z * step[2] + y * step[1];
      for (int x = 0; x < dims.x; ++x, s += step[0]) *dst++ = *s;
    }
  if (!quiet) logInfo(name + ": stored " + o.code() + " (" + from + "); reoriented to RAS");
  return out;
}

// ---------------------------------------------------------------- NIfTI

Status readNiftiVolumes(const fs::path& file, bool all,
                        const std::function<Status(std::shared_ptr<VolumeGrid> grid, int index, int count)>& fn) {
  const std::string name = file.string();
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return Error(name, "", "no such file");
  nifti_set_debug_level(0);  // messages come from us, not from niftilib on stderr
  nifti_image* header = nifti_image_read(name.c_str(), 0);
  if (!header) return Error(name, "", "not a readable NIfTI-1 file (bad or truncated header)");
  struct Free {
    nifti_image* p;
    ~Free() { nifti_image_free(p); }
  } guard{header};
  if (header->ndim < 3) return Error(name, "dim", "has " + std::to_string(header->ndim) + " dimensions, need 3");
  const glm::ivec3 dims(header->nx, header->ny, header->nz);
  // A 4D file holds dim[4] volumes one after the other (time, for a series).
  const int count = all && header->ndim >= 4 ? std::max(1, int(header->dim[4])) : 1;
  for (int d = all ? 5 : 4; d <= header->ndim && d <= 7; ++d)
    if (header->dim[d] > 1) logWarning(name + ": dimension " + std::to_string(d) + " has size " +
                                       std::to_string(header->dim[d]) + "; using the first volume");
  VoxelType type;
  switch (header->datatype) {
    case DT_UINT8: type = VoxelType::UInt8; break;
    case DT_UINT16: type = VoxelType::UInt16; break;
    case DT_INT16: type = VoxelType::Int16; break;
    case DT_INT8:
    case DT_INT32:
    case DT_FLOAT32:
    case DT_FLOAT64: type = VoxelType::Float32; break;
    default:
      return Error(name, "datatype", std::string("voxel type ") + nifti_datatype_string(header->datatype) +
                                         " is not supported (uint8, int8, int16, uint16, int32, float32, float64 are)");
  }
  float toMetres = 1e-3f;  // NIfTI's usual unit, and our assumption when unset
  switch (XYZT_TO_SPACE(header->xyz_units)) {
    case NIFTI_UNITS_METER: toMetres = 1.0f; break;
    case NIFTI_UNITS_MICRON: toMetres = 1e-6f; break;
    default: break;
  }
  vec3 spacing(std::abs(header->dx), std::abs(header->dy), std::abs(header->dz));
  for (int a = 0; a < 3; ++a)
    if (!(spacing[a] > 0.0f) || !std::isfinite(spacing[a])) spacing[a] = 1.0f;
  // The data must be in the file, checked before anything is allocated for
  // it: a .nii holds it after vox_offset, a .nii.gz at most 1032 times its
  // size (deflate's largest ratio).
  if (dims.x >= 1 && dims.y >= 1 && dims.z >= 1 && header->nbyper > 0) {
    const std::string image = header->iname ? header->iname : name;
    const uint64_t need = uint64_t(dims.x) * uint64_t(dims.y) * uint64_t(dims.z) * uint64_t(header->nbyper) * uint64_t(count);
    const uint64_t size = fs::file_size(image, ec);
    unsigned char magic[2] = {0, 0};
    std::ifstream(image, std::ios::binary).read(reinterpret_cast<char*>(magic), 2);
    const bool gz = magic[0] == 0x1f && magic[1] == 0x8b;
    const uint64_t offset = uint64_t(std::max<int64_t>(0, int64_t(header->iname_offset)));
    const uint64_t available = ec ? 0 : gz ? size * 1032 : (size > offset ? size - offset : 0);
    if (need > available)
      return Error(name, "", "voxel data is truncated: the header declares " + (count > 1 ? std::to_string(count) + " volumes of " : std::string()) +
                                 std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" + std::to_string(dims.z) + " voxels of " +
                                 std::to_string(header->nbyper) + " bytes (" + formatBytes(need) + "), the file " +
                                 (gz ? "can hold at most " : "holds ") + formatBytes(available));
  }
  const std::string image = header->iname ? header->iname : name;
  gzFile in = gzopen(image.c_str(), "rb");
  if (!in) return Error(name, "", "cannot open the image data " + image);
  struct Close {
    gzFile f;
    ~Close() { gzclose(f); }
  } closer{in};
  if (gzseek(in, z_off_t(header->iname_offset), SEEK_SET) < 0) return Error(name, "", "cannot seek to the image data");
  for (int volume = 0; volume < count; ++volume) {
    auto grid = VolumeGrid::create(dims, spacing * toMetres, type, count > 1 ? name + " volume " + std::to_string(volume) : name);  // refuses absurd sizes before reading data
    if (!grid) return grid.error();
    // Now the data. niftilib pads a short file with zeros without failing, so
    // read it ourselves (zlib reads .nii and .nii.gz alike) and check the count.
    const size_t n = (*grid)->voxelCount();
    const size_t need = n * size_t(header->nbyper);
    std::vector<unsigned char> bytes(need);
    size_t got = 0;
    while (got < need) {
      const int r = gzread(in, bytes.data() + got, unsigned(std::min<size_t>(need - got, 1u << 30)));
      if (r <= 0) break;
      got += size_t(r);
    }
    if (got < need)
      return Error(name, "", "voxel data is truncated: " + std::to_string(got) + " of " + std::to_string(need) + " bytes" +
                                 (count > 1 ? " of volume " + std::to_string(volume) + " of " + std::to_string(count) : ""));
    const bool swap = header->byteorder != nifti_short_order();
    const double slope = header->scl_slope != 0.0f && std::isfinite(header->scl_slope) ? header->scl_slope : 1.0;
    const double inter = std::isfinite(header->scl_inter) ? header->scl_inter : 0.0;
    float* out = (*grid)->values().data();
    const unsigned char* data = bytes.data();
    switch (header->datatype) {
      case DT_UINT8: convert<uint8_t>(data, n, false, out, slope, inter); break;
      case DT_INT8: convert<int8_t>(data, n, false, out, slope, inter); break;
      case DT_UINT16: convert<uint16_t>(data, n, swap, out, slope, inter); break;
      case DT_INT16: convert<int16_t>(data, n, swap, out, slope, inter); break;
      case DT_INT32: convert<int32_t>(data, n, swap, out, slope, inter); break;
      case DT_FLOAT32: convert<float>(data, n, swap, out, slope, inter); break;
      case DT_FLOAT64: convert<double>(data, n, swap, out, slope, inter); break;
    }
    // Orientation: the sform when set (NIfTI's preferred), else the qform, else
    // none (NIfTI's method 1: the stored axes are taken as RAS). Said once.
    std::shared_ptr<VolumeGrid> g = *grid;
    if (header->sform_code > 0 || header->qform_code > 0) {
      const bool sform = header->sform_code > 0;
      const mat44& m = sform ? header->sto_xyz : header->qto_xyz;
      std::array<glm::dvec3, 3> axes;
      for (int a = 0; a < 3; ++a) axes[size_t(a)] = glm::dvec3(m.m[0][a], m.m[1][a], m.m[2][a]);
      const std::string from = sform ? "sform" : "qform";
      if (std::optional<Orientation> o = orientationOf(axes)) {
        auto r = reorientToRas(g, *o, from, volume > 0);
        if (!r) return r.error();
        g = *r;
      } else if (volume == 0) {
        logWarning(name + ": the " + from + " matrix is degenerate; the stored axes are taken as RAS");
      }
    }
    reportNonFinite(*g, g->finalize(), name);
    if (Status s = fn(std::move(g), volume, count); !s) return s;
  }
  return Ok{};
}

Result<std::shared_ptr<VolumeGrid>> loadNifti(const fs::path& file) {
  std::shared_ptr<VolumeGrid> first;
  Status s = readNiftiVolumes(file, false, [&](std::shared_ptr<VolumeGrid> g, int, int) {
    first = std::move(g);
    return Status(Ok{});
  });
  if (!s) return s.error();
  return first;
}

// ---------------------------------------------------------------- NRRD

Result<std::shared_ptr<VolumeGrid>> loadNrrd(const fs::path& file) {
  const std::string name = file.string();
  Result<std::vector<unsigned char>> all = readBytes(file, 0, UINT64_MAX, "");
  if (!all) return all.error();
  const std::vector<unsigned char>& bytes = *all;
  if (bytes.size() < 8 || std::memcmp(bytes.data(), "NRRD000", 7) != 0)
    return Error(name, "line 1", "not a NRRD file (expected the magic NRRD000X)");
  // Header: lines up to the first empty line.
  std::map<std::string, std::string> fields;
  std::map<std::string, int> fieldLine;
  size_t pos = 0;
  int line = 0;
  bool ended = false;
  while (pos < bytes.size()) {
    size_t end = pos;
    while (end < bytes.size() && bytes[end] != '\n') ++end;
    std::string text(reinterpret_cast<const char*>(bytes.data()) + pos, end - pos);
    if (!text.empty() && text.back() == '\r') text.pop_back();
    pos = end + 1;
    ++line;
    if (line == 1) continue;
    if (text.empty()) {
      ended = true;
      break;
    }
    if (text[0] == '#') continue;
    const auto colon = text.find(": ");
    if (colon == std::string::npos) {
      if (text.find(":=") != std::string::npos) continue;  // key/value pairs: ignored
      return Error(name, "line " + std::to_string(line), "expected 'field: value', got '" + text + "'");
    }
    const std::string key = lower(text.substr(0, colon));
    fields[key] = text.substr(colon + 2);
    fieldLine[key] = line;
  }
  auto where = [&](const std::string& key) {
    return fieldLine.count(key) ? "line " + std::to_string(fieldLine[key]) + " (" + key + ")" : key;
  };
  for (const char* required : {"type", "dimension", "sizes", "encoding"})
    if (!fields.count(required)) return Error(name, "header", std::string("missing required field '") + required + "'");
  const std::string type = lower(fields["type"]);
  struct TypeInfo {
    size_t bytes;
    int kind;  // 0 u8, 1 s8, 2 u16, 3 s16, 4 u32, 5 s32, 6 f32, 7 f64
  };
  const std::map<std::string, TypeInfo> types = {
      {"uchar", {1, 0}}, {"unsigned char", {1, 0}}, {"uint8", {1, 0}}, {"uint8_t", {1, 0}},
      {"char", {1, 1}}, {"signed char", {1, 1}}, {"int8", {1, 1}}, {"int8_t", {1, 1}},
      {"ushort", {2, 2}}, {"unsigned short", {2, 2}}, {"uint16", {2, 2}}, {"uint16_t", {2, 2}},
      {"short", {2, 3}}, {"signed short", {2, 3}}, {"int16", {2, 3}}, {"int16_t", {2, 3}},
      {"uint", {4, 4}}, {"unsigned int", {4, 4}}, {"uint32", {4, 4}}, {"uint32_t", {4, 4}},
      {"int", {4, 5}}, {"signed int", {4, 5}}, {"int32", {4, 5}}, {"int32_t", {4, 5}},
      {"float", {4, 6}}, {"double", {8, 7}}};
  auto typeIt = types.find(type);
  if (typeIt == types.end()) return Error(name, where("type"), "unsupported type '" + fields["type"] + "'");
  const TypeInfo ti = typeIt->second;
  int dimension = 0;
  {
    std::istringstream s(fields["dimension"]);
    s >> dimension;
    if (!s || dimension != 3) return Error(name, where("dimension"), "need a 3-dimensional volume, got '" + fields["dimension"] + "'");
  }
  glm::ivec3 dims(0);
  {
    std::istringstream s(fields["sizes"]);
    long long a = 0, b = 0, c = 0;
    s >> a >> b >> c;
    if (!s || a < 1 || b < 1 || c < 1 || a > (1 << 20) || b > (1 << 20) || c > (1 << 20))
      return Error(name, where("sizes"), "expected three positive sizes, got '" + fields["sizes"] + "'");
    dims = glm::ivec3(int(a), int(b), int(c));
  }
  vec3 spacing(1.0f);
  if (fields.count("spacings")) {
    std::istringstream s(fields["spacings"]);
    for (int a = 0; a < 3; ++a) {
      std::string v;
      s >> v;
      const float f = v == "nan" || v == "NaN" || v.empty() ? 1.0f : std::strtof(v.c_str(), nullptr);
      spacing[a] = f > 0 && std::isfinite(f) ? f : 1.0f;
    }
  }
  // "space directions: (dx,0,0) (0,dy,0) (0,0,dz)": each stored axis's step
  // in "space" (RAS, LPS, LAS, ...): its length is the spacing (when no
  // "spacings" are given), its direction the orientation.
  std::optional<Orientation> orientation;
  if (fields.count("space directions")) {
    std::string s = fields["space directions"];
    for (char& ch : s)
      if (ch == '(' || ch == ')' || ch == ',') ch = ' ';
    std::istringstream in(s);
    std::array<glm::dvec3, 3> axes;
    bool ok = true;
    for (int a = 0; a < 3; ++a) {
      glm::dvec3& v = axes[size_t(a)];
      in >> v.x >> v.y >> v.z;
      const double len = glm::length(v);
      ok = ok && in && len > 0 && std::isfinite(len);
      if (!fields.count("spacings")) spacing[a] = ok && len < 1e30 ? float(len) : 1.0f;
    }
    // The space's axes as RAS signs.
    const std::string space = fields.count("space") ? lower(fields["space"]) : "";
    glm::dvec3 toRas(1.0);
    if (space == "left-posterior-superior" || space == "lps") toRas = glm::dvec3(-1, -1, 1);
    else if (space == "left-anterior-superior" || space == "las") toRas = glm::dvec3(-1, 1, 1);
    else if (space != "right-anterior-superior" && space != "ras")
      logWarning(name + ": " + (space.empty() ? std::string("no anatomical 'space'") : "space '" + fields["space"] + "'") +
                 "; its axes are taken as RAS");
    for (glm::dvec3& v : axes) v *= toRas;
    if (ok) orientation = orientationOf(axes);
    if (!orientation) logWarning(name + ": " + where("space directions") + " is degenerate; the stored axes are taken as RAS");
  }
  const std::string encoding = lower(fields["encoding"]);
  if (encoding != "raw" && encoding != "gzip" && encoding != "gz")
    return Error(name, where("encoding"), "encoding '" + fields["encoding"] + "' is not supported (raw and gzip are)");
  bool swap = false;
  if (ti.bytes > 1) {
    const std::string endian = fields.count("endian") ? lower(fields["endian"]) : "";
    if (endian != "little" && endian != "big")
      return Error(name, where("endian"), "multi-byte types need 'endian: little' or 'endian: big'");
    swap = endian == "big";
  }
  const VoxelType vt = ti.kind == 0 ? VoxelType::UInt8 : ti.kind == 2 ? VoxelType::UInt16 : ti.kind == 3 ? VoxelType::Int16 : VoxelType::Float32;
  const uint64_t need = uint64_t(dims.x) * uint64_t(dims.y) * uint64_t(dims.z) * ti.bytes;
  // The data file, beside the header or below it.
  const bool detached = fields.count("data file") || fields.count("datafile");
  const std::string dataField = fields.count("data file") ? "data file" : "datafile";
  fs::path dataPath;
  if (detached) {
    Result<fs::path> resolved = resolveInside(file.parent_path(), fields[dataField], name);
    if (!resolved) return Error(name, where(dataField), resolved.error().diagnostics().front().message);
    dataPath = *resolved;
    if (Status ok = checkInputFile(dataPath); !ok) return Error(name, where(dataField), ok.error().format());
  }
  // The data must be there before anything is allocated for it: raw bytes
  // as they are, gzip at most 1032 times its size (deflate's largest ratio).
  {
    std::error_code sizeError;
    const uint64_t stored = detached ? fs::file_size(dataPath, sizeError)
                                     : (bytes.size() > pos ? uint64_t(bytes.size() - pos) : 0);
    const uint64_t available = sizeError ? 0 : encoding == "raw" ? stored : stored * 1032;
    if (need > available)
      return Error(name, where("sizes"), "the data is truncated: the header declares " + formatBytes(need) + ", the " +
                                             (detached ? "data file" : "file") + (encoding == "raw" ? " holds " : " can hold at most ") +
                                             formatBytes(available));
  }
  auto grid = VolumeGrid::create(dims, spacing * 1e-3f, vt, name);  // refuses absurd sizes before reading
  if (!grid) return grid.error();
  const size_t n = (*grid)->voxelCount();

  std::vector<unsigned char> payload;
  if (detached) {
    auto raw = readBytes(dataPath, 0, encoding == "raw" ? need : UINT64_MAX, "data file");
    if (!raw) return Error(name, where(dataField), raw.error().format());
    payload = std::move(*raw);
  } else {
    if (!ended) return Error(name, "header", "no blank line after the header, and no 'data file'");
    payload.assign(bytes.begin() + std::ptrdiff_t(std::min(pos, bytes.size())), bytes.end());
  }
  if (encoding == "raw") {
    if (payload.size() < need)
      return Error(name, "data", "data is truncated: " + std::to_string(payload.size()) + " bytes, the header's sizes and type need " +
                                     std::to_string(need));
    if (payload.size() > need) payload.erase(payload.begin(), payload.begin() + std::ptrdiff_t(payload.size() - need));  // skip leading bytes
  } else {
    auto inflated = gunzip(payload, need, name);
    if (!inflated) return inflated.error();
    payload = std::move(*inflated);
  }
  float* out = (*grid)->values().data();
  switch (ti.kind) {
    case 0: convert<uint8_t>(payload.data(), n, false, out); break;
    case 1: convert<int8_t>(payload.data(), n, false, out); break;
    case 2: convert<uint16_t>(payload.data(), n, swap, out); break;
    case 3: convert<int16_t>(payload.data(), n, swap, out); break;
    case 4: convert<uint32_t>(payload.data(), n, swap, out); break;
    case 5: convert<int32_t>(payload.data(), n, swap, out); break;
    case 6: convert<float>(payload.data(), n, swap, out); break;
    case 7: convert<double>(payload.data(), n, swap, out); break;
  }
  std::shared_ptr<VolumeGrid> g = *grid;
  if (orientation) {
    auto r = reorientToRas(g, *orientation, "space directions");
    if (!r) return r.error();
    g = *r;
  }
  reportNonFinite(*g, g->finalize(), name);
  return g;
}

// ---------------------------------------------------------------- raw + sidecar

Result<std::shared_ptr<VolumeGrid>> loadRawWithSidecar(const fs::path& sidecar) {
  Result<std::shared_ptr<JsonDocument>> doc = JsonDocument::load(sidecar);
  if (!doc) return doc.error();
  JsonDiagnostics diag(sidecar.string());
  JsonObjectReader r((*doc)->root(), "", diag);
  const std::optional<std::string> file = r.string("file");
  if (!r.has("file")) r.error("", "missing key 'file' (the raw data file)");
  glm::ivec3 dims(0);
  if (const auto d = r.integers("dims", 3, 1, 1 << 20)) {
    for (int a = 0; a < 3; ++a) dims[a] = int((*d)[size_t(a)]);
  } else if (!r.has("dims")) {
    r.error("", "missing key 'dims' ([x, y, z])");
  }
  const std::string typeName = r.choice("type", "uint8", {"uint8", "uint16", "int16", "float32"});
  if (!r.has("type")) r.error("", "missing key 'type' (uint8, uint16, int16 or float32)");
  const std::string endian = r.choice("endian", "little", {"little", "big"});
  const vec3 spacing = r.vec3Value("spacing", vec3(1.0f));
  if (!(spacing.x > 0 && spacing.y > 0 && spacing.z > 0)) r.error("spacing", "must be positive");
  const std::string units = r.choice("units", "mm", {"mm", "m"});
  const int64_t header = r.integer("headerBytes", 0, 0, int64_t(1) << 40);
  r.finish();
  if (!diag.ok()) return diag.errors();
  const VoxelType type = typeName == "uint8" ? VoxelType::UInt8 : typeName == "uint16" ? VoxelType::UInt16
                         : typeName == "int16" ? VoxelType::Int16 : VoxelType::Float32;
  Result<fs::path> resolved = resolveInside(sidecar.parent_path(), *file, sidecar.string());
  if (!resolved) return Error(sidecar.string(), "/file", resolved.error().diagnostics().front().message);
  const fs::path raw = *resolved;
  if (Status ok = checkInputFile(raw); !ok) return Error(sidecar.string(), "/file", ok.error().format());
  // The file's size must match before anything is allocated for it.
  std::error_code ec;
  const uint64_t fileSize = fs::file_size(raw, ec);
  if (ec) return Error(sidecar.string(), "/file", raw.string() + ": no such file");
  const uint64_t need = uint64_t(header) + uint64_t(dims.x) * uint64_t(dims.y) * uint64_t(dims.z) * bytesOf(type);
  if (fileSize != need)
    return Error(sidecar.string(), "/dims",
                 "dimensions " + std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" + std::to_string(dims.z) +
                     " of " + typeName + " need " + std::to_string(need) + " bytes, but " + raw.string() + " has " +
                     std::to_string(fileSize));
  auto grid = VolumeGrid::create(dims, spacing * (units == "mm" ? 1e-3f : 1.0f), type, raw.string());
  if (!grid) return Error(sidecar.string(), "/dims", grid.error().diagnostics().front().message);
  const size_t n = (*grid)->voxelCount();
  auto data = readBytes(raw, uint64_t(header), uint64_t(n) * bytesOf(type), "");
  if (!data) return data.error();
  const bool swap = endian == "big";
  float* out = (*grid)->values().data();
  switch (type) {
    case VoxelType::UInt8: convert<uint8_t>(data->data(), n, false, out); break;
    case VoxelType::UInt16: convert<uint16_t>(data->data(), n, swap, out); break;
    case VoxelType::Int16: convert<int16_t>(data->data(), n, swap, out); break;
    case VoxelType::Float32: convert<float>(data->data(), n, swap, out); break;
  }
  reportNonFinite(**grid, (*grid)->finalize(), sidecar.string());
  return grid;
}

Result<std::shared_ptr<VolumeGrid>> loadVolume(const fs::path& file) {
  const std::string n = lower(file.filename().string());
  auto ends = [&](const std::string& e) { return n.size() >= e.size() && n.compare(n.size() - e.size(), e.size(), e) == 0; };
  if (ends(".nii") || ends(".nii.gz") || ends(".hdr") || ends(".img")) return loadNifti(file);
  if (ends(".nrrd") || ends(".nhdr")) return loadNrrd(file);
  if (ends(".json")) return loadRawWithSidecar(file);
  return Error(file.string(), "", "unknown volume format (expected .nii, .nii.gz, .nrrd, .nhdr, or a .json sidecar for raw data)");
}

// ---------------------------------------------------------------- writers

namespace {
std::vector<unsigned char> encode(const VolumeGrid& g, VoxelType type) {
  const size_t bytes = bytesOf(type);
  std::vector<unsigned char> out(g.voxelCount() * bytes);
  for (size_t i = 0; i < g.voxelCount(); ++i) {
    const float v = g.values()[i];
    switch (type) {
      case VoxelType::UInt8: out[i] = uint8_t(std::clamp(std::lround(v), 0L, 255L)); break;
      case VoxelType::UInt16: {
        const uint16_t s = uint16_t(std::clamp(std::lround(v), 0L, 65535L));
        std::memcpy(&out[i * 2], &s, 2);
        break;
      }
      case VoxelType::Int16: {
        const int16_t s = int16_t(std::clamp(std::lround(v), -32768L, 32767L));
        std::memcpy(&out[i * 2], &s, 2);
        break;
      }
      case VoxelType::Float32: std::memcpy(&out[i * 4], &v, 4); break;
    }
  }
  return out;
}

// The millimetres to write for a spacing of `metres`: the float the loader
// turns back into exactly `metres` (float(mm) * 1e-3f), so that a volume
// written and read again samples at the same places.
float millimetresFor(float metres) {
  float mm = metres * 1000.0f;
  for (int step = 0; step < 8 && mm * 1e-3f != metres; ++step)
    mm = std::nextafter(mm, mm * 1e-3f < metres ? INFINITY : 0.0f);
  return mm;
}

vec3 millimetresFor(const vec3& metres) {
  return vec3(millimetresFor(metres.x), millimetresFor(metres.y), millimetresFor(metres.z));
}
}  // namespace

Status writeNrrd(const VolumeGrid& g, const fs::path& file, bool gzip, VoxelType type) {
  std::vector<unsigned char> data = encode(g, type);
  if (gzip) {
    // One gzip stream, fed in pieces zlib's 32-bit counts can hold.
    std::vector<unsigned char> z(compressBound(uLong(data.size())) + 64);
    z_stream s{};
    if (deflateInit2(&s, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK)  // gzip wrapper
      return Error(file.string(), "", "zlib could not start compressing");
    constexpr size_t kPiece = size_t(1) << 30;
    size_t in = 0;
    int status = Z_OK;
    while (status == Z_OK) {
      const size_t take = std::min(kPiece, data.size() - in);
      s.next_in = data.data() + in;
      s.avail_in = unsigned(take);
      in += take;
      const size_t room = std::min(kPiece, z.size() - size_t(s.total_out));
      s.next_out = z.data() + s.total_out;
      s.avail_out = unsigned(room);
      status = deflate(&s, in == data.size() ? Z_FINISH : Z_NO_FLUSH);
      in -= s.avail_in;  // what it did not take this time
    }
    z.resize(size_t(s.total_out));
    deflateEnd(&s);
    if (status != Z_STREAM_END) return Error(file.string(), "", "zlib could not compress the voxels");
    data = std::move(z);
  }
  std::ofstream out(file, std::ios::binary);
  if (!out) return Error(file.string(), "", "cannot open for writing");
  const char* tn = type == VoxelType::UInt8 ? "uchar" : type == VoxelType::UInt16 ? "ushort" : type == VoxelType::Int16 ? "short" : "float";
  const vec3 mm = millimetresFor(g.spacing());
  out.precision(9);  // every float exactly
  out << "NRRD0004\n# written by nimbus\ntype: " << tn << "\ndimension: 3\nsizes: " << g.dims().x << " " << g.dims().y
      << " " << g.dims().z << "\nspace: right-anterior-superior\nspace directions: (" << mm.x << ",0,0) (0," << mm.y
      << ",0) (0,0," << mm.z << ")\nendian: little\nencoding: "
      << (gzip ? "gzip" : "raw") << "\n\n";
  out.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size()));
  if (!out) return Error(file.string(), "", "write failed");
  return Ok{};
}

Status writeRawWithSidecar(const VolumeGrid& g, const fs::path& sidecar, VoxelType type) {
  fs::path raw = sidecar;
  raw.replace_extension(".raw");
  const std::vector<unsigned char> data = encode(g, type);
  {
    std::ofstream out(raw, std::ios::binary);
    if (!out) return Error(raw.string(), "", "cannot open for writing");
    out.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size()));
  }
  nlohmann::json j;
  j["file"] = raw.filename().string();
  j["dims"] = {g.dims().x, g.dims().y, g.dims().z};
  j["type"] = voxelTypeName(type);
  j["endian"] = "little";
  const vec3 mm = millimetresFor(g.spacing());
  j["spacing"] = {mm.x, mm.y, mm.z};
  j["units"] = "mm";
  std::ofstream out(sidecar);
  if (!out) return Error(sidecar.string(), "", "cannot open for writing");
  out << j.dump(2) << "\n";
  return Ok{};
}

Result<std::shared_ptr<VolumeGrid>> openVolumeSource(const std::string& spec, const fs::path& baseDir) {
  if (spec.rfind("phantom:", 0) == 0) {
    std::string name = spec.substr(8);
    int n = 64;
    const auto colon = name.find(':');
    if (colon != std::string::npos) {
      const std::string size = name.substr(colon + 1);
      char* end = nullptr;
      const long v = std::strtol(size.c_str(), &end, 10);
      if (size.empty() || *end != '\0' || v < 2 || v > 1024)
        return Error(spec, "", "expected phantom:<name>:<size> with a size of 2 to 1024 voxels, got '" + size + "'");
      n = int(v);
      name = name.substr(0, colon);
    }
    return makePhantom(name, n);
  }
  if (spec.rfind("mricron:", 0) == 0) {
    const std::string file = spec.substr(8);
    if (file.empty() || file.find('/') != std::string::npos || file == "." || file == "..")
      return Error(spec, "", "'" + file + "' lies outside the mricron templates folder (give a file name of it)");
    const fs::path p = mricronTemplate(file);
    if (!p.empty()) return loadVolume(p);
    const std::vector<std::string> there = mricronTemplates();
    if (there.empty())
      return Error(spec, "", "not found: install the Debian package mricron-data (scripts/setup.sh does)");
    std::string list;
    for (const std::string& t : there) list += (list.empty() ? "" : ", ") + t;
    return Error(spec, "", "no such template; mricron-data has: " + list);
  }
  const fs::path p(spec);
  return loadVolume(p.is_absolute() ? p : baseDir / p);
}

std::vector<std::string> mricronTemplates() {
  std::vector<std::string> names;
  for (const char* dir : {"/usr/share/mricron/templates", "/usr/lib/mricron/templates"}) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string n = e.path().filename().string();
      if (e.is_regular_file(ec) && (n.ends_with(".nii") || n.ends_with(".nii.gz"))) names.push_back(n);
    }
    if (!names.empty()) break;
  }
  std::sort(names.begin(), names.end());
  return names;
}

fs::path mricronTemplate(const std::string& name) {
  for (const char* dir : {"/usr/share/mricron/templates", "/usr/lib/mricron/templates"}) {
    const fs::path p = fs::path(dir) / name;
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p;
  }
  return {};
}

// ---------------------------------------------------------------- series

Result<std::string> formatFramePattern(const std::string& pattern, int n) {
  std::string out;
  int conversions = 0;
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') {
      out += pattern[i];
      continue;
    }
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      out += '%';
      ++i;
      continue;
    }
    // %d or %0<width>d
    size_t j = i + 1;
    const bool zeros = j < pattern.size() && pattern[j] == '0';
    if (zeros) ++j;
    int width = 0;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j])) && width < 100)
      width = width * 10 + (pattern[j++] - '0');
    if (j >= pattern.size() || pattern[j] != 'd' || width >= 100)
      return Error(pattern, "", "a frame pattern takes one integer as %d or %0Nd (%% for a percent sign)");
    std::string digits = std::to_string(n);
    if (int(digits.size()) < width) digits.insert(0, size_t(width) - digits.size(), zeros ? '0' : ' ');
    out += digits;
    ++conversions;
    i = j;
  }
  if (conversions != 1) return Error(pattern, "", "a frame pattern takes exactly one %d or %0Nd (the frame number)");
  return out;
}

namespace {

// What a store is made from: the spec, and the size and time of each file it
// reads (a changed file makes the store again).
uint64_t seriesSourceKey(const SeriesSpec& spec, const fs::path& baseDir) {
  Hasher h;
  auto text = [&](const std::string& t) {
    h.add(t.size());
    for (char c : t) h.add(c);
  };
  auto file = [&](const fs::path& p) {
    text(p.string());
    std::error_code ec;
    h.add(uint64_t(fs::file_size(p, ec)));
    h.add(int64_t(fs::last_write_time(p, ec).time_since_epoch().count()));
  };
  h.add(uint32_t(1));  // the store's format
  text(spec.procedural);
  h.add(spec.size).add(spec.frames).add(spec.first).add(spec.emptyUpTo.has_value()).add(spec.emptyUpTo.value_or(0.0f));
  h.add(spec.outOfCore->spanFrames).add(spec.outOfCore->blockMB);
  if (!spec.nifti.empty()) file(fs::path(spec.nifti).is_absolute() ? fs::path(spec.nifti) : baseDir / spec.nifti);
  if (!spec.files.empty())
    for (int f = 0; f < spec.frames; ++f)
      if (Result<std::string> name = formatFramePattern(spec.files, spec.first + f))
        file(fs::path(*name).is_absolute() ? fs::path(*name) : baseDir / *name);
  return h.value;
}

fs::path defaultStoreRoot() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x) / "nimbus" / "series";
  if (const char* home = std::getenv("HOME"); home && *home) return fs::path(home) / ".cache" / "nimbus" / "series";
  return fs::temp_directory_path() / "nimbus-series";
}

}  // namespace

Result<std::shared_ptr<const VolumeSeries>> openSeriesSource(const SeriesSpec& spec, const fs::path& baseDir) {
  std::optional<SeriesStoreParams> store;
  if (spec.outOfCore) {
    SeriesStoreParams p;
    p.sourceKey = seriesSourceKey(spec, baseDir);
    char name[32];
    std::snprintf(name, sizeof name, "%016llx", (unsigned long long)p.sourceKey);
    const std::string& folder = spec.outOfCore->folder;
    p.folder = folder.empty() ? defaultStoreRoot() / name : fs::path(folder).is_absolute() ? fs::path(folder) : baseDir / folder;
    p.memoryBudget = uint64_t(spec.outOfCore->memoryBudgetMB * 1048576.0);
    p.spanFrames = spec.outOfCore->spanFrames;
    p.blockBytes = uint64_t(spec.outOfCore->blockMB * 1048576.0);
    // A store made from the same source is reused.
    Result<std::shared_ptr<const StreamedSeries>> open = StreamedSeries::open(p.folder, p.sourceKey, p.memoryBudget);
    if (open) {
      logInfo(p.folder.string() + ": series store reused (" + std::to_string((*open)->frames()) + " frames, " +
              std::to_string((*open)->blocks()) + " blocks)");
      return std::shared_ptr<const VolumeSeries>(*open);
    }
    if (fs::exists(p.folder / "index.bin")) logInfo(open.error().format() + ": made again");
    logInfo(p.folder.string() + ": writing the series store (once for this source)");
    store = p;
  }
  SeriesEncoder encoder(store);
  if (!spec.procedural.empty()) {
    if (!store) {
      Result<std::shared_ptr<const TrleSeries>> s = makeSeriesPhantom(spec.procedural, spec.size, spec.frames);
      if (!s) return s.error();
      return std::shared_ptr<const VolumeSeries>(*s);
    }
    if (Status s = encodeSeriesPhantom(spec.procedural, spec.size, spec.frames, encoder); !s) return s.error();
    return encoder.finish();
  }
  std::optional<TrleParams> params;
  auto add = [&](const VolumeGrid& g, const std::string& where) -> Status {
    if (!params) {
      params.emplace();
      params->emptyUpTo = spec.emptyUpTo.value_or(g.minValue());
      params->emptyValue = std::min(*params->emptyUpTo, g.minValue());
    }
    return encoder.add(g, *params, where);
  };
  if (!spec.nifti.empty()) {
    const fs::path file = fs::path(spec.nifti).is_absolute() ? fs::path(spec.nifti) : baseDir / spec.nifti;
    Status s = readNiftiVolumes(file, true, [&](std::shared_ptr<VolumeGrid> g, int index, int count) {
      if (Status a = add(*g, file.string() + " volume " + std::to_string(index)); !a) return a;
      if (index == 0 || index + 1 == count || (index + 1) % 10 == 0)
        logInfo(file.string() + ": volume " + std::to_string(index + 1) + " of " + std::to_string(count) + " encoded");
      return Status(Ok{});
    });
    if (!s) return s.error();
    return encoder.finish();
  }
  for (int f = 0; f < spec.frames; ++f) {
    Result<std::string> name = formatFramePattern(spec.files, spec.first + f);
    if (!name) return name.error();
    fs::path file = fs::path(*name).is_absolute() ? fs::path(*name) : baseDir / *name;
    std::error_code ec;
    if (!fs::is_regular_file(file, ec))
      return Error(file.string(), "", "frame " + std::to_string(f) + " of the series (number " + std::to_string(spec.first + f) +
                                          " of '" + spec.files + "') is missing");
    Result<std::shared_ptr<VolumeGrid>> g = loadVolume(file);
    if (!g) return g.error();
    if (Status s = add(**g, file.string()); !s) return s.error();
    if (f == 0 || f + 1 == spec.frames || (f + 1) % 10 == 0)
      logInfo(file.string() + ": frame " + std::to_string(f + 1) + " of " + std::to_string(spec.frames) + " encoded");
  }
  return encoder.finish();
}

}  // namespace nimbus
