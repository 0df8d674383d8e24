#include "nimbus/content/terrain_sources.h"

#include <OpenImageIO/imageio.h>
#include <cpl_conv.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <optional>
#include <fstream>
#include <mutex>

#include "nimbus/content/noise.h"
#include "nimbus/engine/input_file.h"
#include "nimbus/engine/log.h"
#include "nimbus/engine/memory_budget.h"
#include "nimbus/engine/parallel.h"

namespace nimbus {

namespace {

float ridged(float x, float y, uint32_t seed, int octaves) {
  // Musgrave's ridged multifractal: 1 - |noise|, squared, each octave weighted by the previous.
  float sum = 0.0f, frequency = 1.0f, amplitude = 1.0f, weight = 1.0f, norm = 0.0f;
  for (int o = 0; o < octaves; ++o) {
    float s = 1.0f - std::abs(gradientNoise2(x * frequency, y * frequency, seed + 7919u * uint32_t(o)));
    s *= s;
    s *= weight;
    weight = std::clamp(s * 2.0f, 0.0f, 1.0f);
    sum += s * amplitude;
    norm += amplitude;
    frequency *= 2.0f;
    amplitude *= 0.5f;
  }
  return sum / norm;
}

}  // namespace

Result<std::shared_ptr<HeightField>> makeProceduralTerrain(const ProceduralTerrainParams& p) {
  if (!isPowerOfTwoPlusOne(p.size)) return Error("procedural terrain", "size", "must be 2^n + 1");
  const int n = p.size;
  std::vector<float> h(size_t(n) * size_t(n));
  // Features scale with the extent in samples so that a 2049 field is the
  // paper's size; 8 major ranges across.
  const int octaves = std::max(4, int(std::log2(float(n))) - 1);
  parallelFor(0, n, 8, [&](IndexRange r) {
    for (int j = r.begin(); j != r.end(); ++j)
      for (int i = 0; i < n; ++i) {
        const float x = 6.0f * float(i) / float(n - 1), y = 6.0f * float(j) / float(n - 1);
        const float wx = x + 0.6f * fbm2(x * 0.7f + 3.1f, y * 0.7f, p.seed ^ 0x51u, 4);
        const float wy = y + 0.6f * fbm2(x * 0.7f, y * 0.7f + 8.3f, p.seed ^ 0xa7u, 4);
        const float mountains = ridged(wx, wy, p.seed, octaves);
        const float hills = 0.5f + 0.5f * fbm2(x * 1.7f, y * 1.7f, p.seed ^ 0x3c3u, octaves);
        const float mask = std::clamp(0.5f + 0.9f * fbm2(x * 0.35f + 11.0f, y * 0.35f, p.seed ^ 0x99u, 3), 0.0f, 1.0f);
        float v = 0.22f * hills + mask * mountains;
        v = std::pow(std::max(v, 0.0f), 1.6f);  // flat valley floors, steep crests
        h[size_t(j) * size_t(n) + size_t(i)] = v;
      }
  });
  const auto [lo, hi] = std::minmax_element(h.begin(), h.end());
  const float a = *lo, scale = p.height / std::max(1e-6f, *hi - *lo);
  for (float& v : h) v = (v - a) * scale;
  return std::make_shared<HeightField>(n, p.spacing, std::move(h),
                                       "procedural terrain " + std::to_string(n) + "^2 seed " + std::to_string(p.seed));
}

namespace {

// The grid a w x h field is resampled to (2^n + 1 on a side), with its
// C-LOD arrays and tiles: about 16 bytes a sample.
Status checkHeightFieldMemory(int w, int h, const std::string& file) {
  int n = 3;
  while (n < std::max(w, h)) n = 2 * n - 1;
  return checkMemory({uint64_t(n), uint64_t(n), 16},
                     "a height field of " + std::to_string(n) + "x" + std::to_string(n) + " samples (resampled from " +
                         std::to_string(w) + "x" + std::to_string(h) + ")",
                     file);
}

// Heights must be positions the renderer can hold: finite and within
// kMaxCoordinate (1e9 m) after heightScale and heightOffset.
Status checkHeights(const std::vector<float>& v, const std::string& file) {
  for (size_t k = 0; k < v.size(); ++k)
    if (!(std::abs(v[k]) <= kMaxCoordinate))
    {
      char value[32];
      std::snprintf(value, sizeof value, "%g", double(v[k]));
      return Error(file, "", "sample " + std::to_string(k) + " is " + value +
                                 " m after heightScale and heightOffset: heights must lie within 1e9 m");
    }
  return Ok{};
}

// Voids (SRTM's, a DEM's nodata) filled smoothly in linear time: Laplace's equation over the
// voids with the valid samples fixed, by a cascade from coarse to fine
// (cascadic multigrid). The valid samples are averaged down a pyramid of
// half-size levels (a coarse sample is known when any of its 2x2 is); from
// the top down, each level's unknown samples take the bilinear value of the
// level above and are then relaxed towards the mean of their 4 neighbours
// (Jacobi sweeps, known samples fixed). A plane stays close to a plane (a
// harmonic function), a tile with one valid sample becomes flat at its
// height, and the work is about 12 sweeps of the tile whatever the voids.
// Any width and height.
void fillVoids(std::vector<float>& values, const std::vector<uint8_t>& isVoid, int width, int height) {
  struct Level {
    int w = 0, h = 0;
    std::vector<float> value;
    std::vector<uint8_t> known;
    size_t at(int x, int y) const { return size_t(y) * size_t(w) + size_t(x); }
  };
  std::vector<Level> levels(1);
  levels[0].w = width;
  levels[0].h = height;
  levels[0].value = values;
  levels[0].known.resize(isVoid.size());
  for (size_t k = 0; k < isVoid.size(); ++k) levels[0].known[k] = !isVoid[k];
  // Pull: the mean of the known children.
  while (levels.back().w > 1 || levels.back().h > 1) {
    const Level& fine = levels.back();
    Level coarse;
    coarse.w = (fine.w + 1) / 2, coarse.h = (fine.h + 1) / 2;
    coarse.value.assign(size_t(coarse.w) * size_t(coarse.h), 0.0f);
    coarse.known.assign(coarse.value.size(), 0);
    for (int j = 0; j < coarse.h; ++j)
      for (int i = 0; i < coarse.w; ++i) {
        double sum = 0.0;
        int count = 0;
        for (int dj = 0; dj < 2; ++dj)
          for (int di = 0; di < 2; ++di) {
            const int x = 2 * i + di, y = 2 * j + dj;
            if (x >= fine.w || y >= fine.h) continue;
            const size_t f = fine.at(x, y);
            if (fine.known[f]) sum += fine.value[f], ++count;
          }
        const size_t c = coarse.at(i, j);
        if (count) coarse.value[c] = float(sum / count), coarse.known[c] = 1;
      }
    levels.push_back(std::move(coarse));
  }
  // Push and relax, from the level below the top down to the tile.
  constexpr int kSweeps = 8;
  for (int l = int(levels.size()) - 2; l >= 0; --l) {
    Level& fine = levels[size_t(l)];
    const Level& coarse = levels[size_t(l) + 1];
    auto at = [&](int x, int y) { return coarse.value[coarse.at(std::clamp(x, 0, coarse.w - 1), std::clamp(y, 0, coarse.h - 1))]; };
    std::vector<size_t> unknown;
    for (int j = 0; j < fine.h; ++j)
      for (int i = 0; i < fine.w; ++i) {
        const size_t k = fine.at(i, j);
        if (fine.known[k]) continue;
        unknown.push_back(k);
        // Fine sample i lies at (i - 0.5) / 2 in the coarse level's samples.
        const float x = (float(i) - 0.5f) * 0.5f, y = (float(j) - 0.5f) * 0.5f;
        const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
        const float fx = x - float(x0), fy = y - float(y0);
        fine.value[k] = (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
                        fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
      }
    std::vector<float> next(unknown.size());
    for (int sweep = 0; sweep < kSweeps; ++sweep) {
      for (size_t u = 0; u < unknown.size(); ++u) {
        const int i = int(unknown[u] % size_t(fine.w)), j = int(unknown[u] / size_t(fine.w));
        float sum = 0.0f;
        int count = 0;
        const int d[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
        for (const auto& o : d) {
          const int a = i + o[0], b = j + o[1];
          if (a < 0 || b < 0 || a >= fine.w || b >= fine.h) continue;
          sum += fine.value[fine.at(a, b)];
          ++count;
        }
        next[u] = sum / float(count);
      }
      for (size_t u = 0; u < unknown.size(); ++u) fine.value[unknown[u]] = next[u];
    }
  }
  values = std::move(levels[0].value);
}

// The latitude of an SRTM tile's south edge from its name: N47E008 -> 47,
// S13W072 -> -13; nullopt when the name is not of that form.
std::optional<float> hgtLatitude(const std::filesystem::path& file) {
  const std::string stem = file.stem().string();
  if (stem.size() < 7 || (stem[0] != 'N' && stem[0] != 'S' && stem[0] != 'n' && stem[0] != 's')) return std::nullopt;
  if (!std::isdigit(static_cast<unsigned char>(stem[1])) || !std::isdigit(static_cast<unsigned char>(stem[2]))) return std::nullopt;
  if (std::toupper(static_cast<unsigned char>(stem[3])) != 'E' && std::toupper(static_cast<unsigned char>(stem[3])) != 'W') return std::nullopt;
  const int degrees = (stem[1] - '0') * 10 + (stem[2] - '0');
  if (degrees > 89) return std::nullopt;
  return float(std::toupper(static_cast<unsigned char>(stem[0])) == 'S' ? -degrees : degrees);
}

Result<std::shared_ptr<HeightField>> loadHgt(const std::filesystem::path& file, const HeightFileParams& params) {
  if (Status ok = checkInputFile(file); !ok) return ok.error();
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(file, ec);
  if (ec) return Error(file.string(), "", "no such file");
  int n = 0;
  if (bytes == 2ull * 1201 * 1201) n = 1201;
  else if (bytes == 2ull * 3601 * 3601) n = 3601;
  else
    return Error(file.string(), "", "is " + std::to_string(bytes) + " bytes; an SRTM tile has " +
                                        std::to_string(2 * 1201 * 1201) + " (3 arc-seconds) or " +
                                        std::to_string(2ull * 3601 * 3601) + " (1 arc-second)");
  std::ifstream in(file, std::ios::binary);
  std::vector<uint8_t> raw(bytes);
  if (!in.read(reinterpret_cast<char*>(raw.data()), std::streamsize(bytes)))
    return Error(file.string(), "", "cannot read the file");
  std::vector<float> v(size_t(n) * size_t(n));
  std::vector<uint8_t> isVoid(v.size(), 0);
  size_t voids = 0;
  for (size_t k = 0; k < v.size(); ++k) {
    const int16_t s = int16_t(uint16_t(raw[2 * k]) << 8 | uint16_t(raw[2 * k + 1]));
    if (s == -32768) {
      isVoid[k] = 1;
      ++voids;
    }
    v[k] = float(s);
  }
  if (voids == v.size()) return Error(file.string(), "", "every sample is a void (-32768)");
  fillVoids(v, isVoid, n, n);
  // Rows run north to south in the file; ours run along +z (south), so keep them.
  for (float& x : v) x = x * params.heightScale + params.heightOffset;
  if (Status ok = checkHeights(v, file.string()); !ok) return ok.error();
  // 1 or 3 arc-seconds: north-south a fixed length (111.2 km a degree), east-
  // west shorter by cos(latitude) at the tile's middle row, the latitude of
  // its south edge read from the name (N47E008.hgt: 47 N to 48 N).
  const float northSouth = (n == 1201 ? 3.0f : 1.0f) * 111195.0f / 3600.0f;
  std::optional<float> latitude = hgtLatitude(file);
  if (!latitude && !(params.spacing.x > 0.0f))
    logWarning(file.string() + ": the name does not give the latitude (like N47E008.hgt); east-west spacing taken as north-south");
  const float eastWest = northSouth * (latitude ? std::cos(glm::radians(*latitude + 0.5f)) : 1.0f);
  const vec2 spacing(params.spacing.x > 0.0f ? params.spacing.x : eastWest, params.spacing.y > 0.0f ? params.spacing.y : northSouth);
  return std::make_shared<HeightField>(resampleToPowerOfTwoPlusOne(n, n, v, spacing, file.string()));
}

// DEMs through GDAL (GeoTIFF, ESRI ASCII grids, and the other rasters GDAL
// reads): band 1, its nodata value as voids (filled like SRTM voids), the
// spacing from the geotransform in the CRS's units (metres for projected
// CRSs, converted from feet and other linear units; degrees for geographic
// ones, converted at the raster's middle latitude), heights in metres from
// the band's unit ("ft", "us-ft" converted). A raster without a CRS is
// taken as metres, with a note.
Result<std::shared_ptr<HeightField>> loadWithGdal(const std::filesystem::path& file, const HeightFileParams& params) {
  const std::string name = file.string();
  static std::once_flag registered;
  std::call_once(registered, [] {
    GDALAllRegister();
    CPLSetErrorHandler(CPLQuietErrorHandler);  // errors come back through us, with the file's name
  });
  struct Close {
    GDALDatasetH d;
    ~Close() {
      if (d) GDALClose(d);
    }
  } ds{GDALOpenEx(name.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr)};
  if (!ds.d) {
    const std::string why = CPLGetLastErrorMsg();
    return Error(name, "", "cannot read the raster" + (why.empty() ? std::string(" (not a format GDAL reads, or corrupt)") : ": " + why));
  }
  const int w = GDALGetRasterXSize(ds.d), h = GDALGetRasterYSize(ds.d);
  if (w < 2 || h < 2) return Error(name, "", "the raster is smaller than 2x2");
  if (w > 16385 || h > 16385) return Error(name, "", "larger than 16385 samples per side");
  if (GDALGetRasterCount(ds.d) < 1) return Error(name, "", "the raster has no band");
  if (Status fits = checkHeightFieldMemory(w, h, name); !fits) return fits.error();
  GDALRasterBandH band = GDALGetRasterBand(ds.d, 1);
  std::vector<float> v(size_t(w) * size_t(h));
  if (GDALRasterIO(band, GF_Read, 0, 0, w, h, v.data(), w, h, GDT_Float32, 0, 0) != CE_None)
    return Error(name, "", std::string("cannot decode the raster: ") + CPLGetLastErrorMsg());
  // Voids: the nodata value, and anything not finite.
  int hasNoData = 0;
  const double noData = GDALGetRasterNoDataValue(band, &hasNoData);
  std::vector<uint8_t> isVoid(v.size(), 0);
  size_t voids = 0;
  for (size_t k = 0; k < v.size(); ++k)
    if (!std::isfinite(v[k]) || (hasNoData && (double(v[k]) == noData || float(noData) == v[k]))) isVoid[k] = 1, ++voids;
  if (voids == v.size()) return Error(name, "", "every sample is nodata");
  // Heights in metres.
  const std::string unit = GDALGetRasterUnitType(band) ? GDALGetRasterUnitType(band) : "";
  double heightUnit = 1.0;
  if (unit == "ft" || unit == "foot" || unit == "feet") heightUnit = 0.3048;
  else if (unit == "us-ft" || unit == "US survey foot") heightUnit = 1200.0 / 3937.0;
  for (size_t k = 0; k < v.size(); ++k)
    if (!isVoid[k]) v[k] = float(double(v[k]) * heightUnit);
  if (voids) {
    fillVoids(v, isVoid, w, h);
    logInfo(name + ": " + std::to_string(voids) + " nodata samples filled smoothly");
  }
  for (float& x : v) x = x * params.heightScale + params.heightOffset;
  if (Status ok = checkHeights(v, name); !ok) return ok.error();
  // Spacing from the georeferencing.
  double gt[6] = {0, 1, 0, 0, 0, -1};
  const bool georeferenced = GDALGetGeoTransform(ds.d, gt) == CE_None;
  if (georeferenced && (gt[2] != 0.0 || gt[4] != 0.0))
    logWarning(name + ": the raster is rotated in its CRS; the rotation is ignored");
  vec2 spacing(30.0f);
  std::string frame = "no georeferencing: 30 m samples unless \"spacing\" says";
  if (georeferenced) {
    double sx = std::abs(gt[1]), sy = std::abs(gt[5]);
    OGRSpatialReferenceH srs = GDALGetSpatialRef(ds.d);
    if (srs && OSRIsGeographic(srs)) {
      const double middle = gt[3] + gt[5] * 0.5 * double(h);  // latitude of the middle row
      const double metresPerDegree = 111195.0;  // the mean Earth radius's degree
      sx *= metresPerDegree * std::cos(middle * 3.14159265358979323846 / 180.0);
      sy *= metresPerDegree;
      frame = "geographic CRS, degrees at latitude " + std::to_string(int(std::lround(middle)));
    } else if (srs) {
      char* unitName = nullptr;
      const double toMetres = OSRGetLinearUnits(srs, &unitName);
      sx *= toMetres, sy *= toMetres;
      frame = std::string("projected CRS in ") + (unitName ? unitName : "metres");
    } else {
      frame = "no CRS: the geotransform is taken as metres";
    }
    if (!(sx > 0.0 && sy > 0.0 && sx < 1e6 && sy < 1e6)) return Error(name, "", "the geotransform's pixel size is not usable");
    spacing = vec2(float(sx), float(sy));
  }
  if (params.spacing.x > 0.0f) spacing.x = params.spacing.x;
  if (params.spacing.y > 0.0f) spacing.y = params.spacing.y;
  logInfo(name + ": " + std::to_string(w) + "x" + std::to_string(h) + " samples (" + frame + "), spacing " +
          std::to_string(spacing.x) + " x " + std::to_string(spacing.y) + " m");
  return std::make_shared<HeightField>(resampleToPowerOfTwoPlusOne(w, h, v, spacing, name));
}

}  // namespace

Result<std::shared_ptr<HeightField>> loadHeightField(const std::filesystem::path& file, const HeightFileParams& params) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext == ".hgt") return loadHgt(file, params);
  if (Status ok = checkInputFile(file); !ok) return ok.error();
  if (ext == ".tif" || ext == ".tiff" || ext == ".asc" || ext == ".dem" || ext == ".img" || ext == ".vrt")
    return loadWithGdal(file, params);
  if (ext != ".png")
    return Error(file.string(), "", "unknown height-field format '" + ext + "' (use .png, .tif, .tiff, .asc, .dem, .img, .vrt or .hgt)");
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) return Error(file.string(), "", "cannot read the image: " + OIIO::geterror());
  const OIIO::ImageSpec spec = in->spec();
  if (spec.width < 2 || spec.height < 2) return Error(file.string(), "", "the image is smaller than 2x2");
  if (spec.width > 16385 || spec.height > 16385) return Error(file.string(), "", "larger than 16385 samples per side");
  if (spec.nchannels > 4)
    return Error(file.string(), "", "has " + std::to_string(spec.nchannels) +
                                        " channels per sample; a height field has 1 (the first of up to 4 is read)");
  if (Status fits = checkHeightFieldMemory(spec.width, spec.height, file.string()); !fits) return fits.error();
  const OIIO::TypeDesc fmt = spec.format;
  if (fmt.basetype != OIIO::TypeDesc::UINT16)
    return Error(file.string(), "", "a PNG height field must be 16-bit (this one is " + std::string(fmt.c_str()) + ")");
  std::vector<float> px(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data()))
    return Error(file.string(), "", "cannot decode the image: " + in->geterror());
  in->close();
  // OIIO gives 16-bit samples normalised to [0, 1]: back to stored units.
  // (Only 16-bit PNG comes this way; TIFF and the other DEMs go through GDAL.)
  const double unit = 65535.0;
  std::vector<float> v(size_t(spec.width) * size_t(spec.height));
  for (size_t k = 0; k < v.size(); ++k) {
    const double x = double(px[k * size_t(spec.nchannels)]) * unit;
    if (!std::isfinite(x)) return Error(file.string(), "", "sample " + std::to_string(k) + " is not finite");
    v[k] = float(x * params.heightScale + params.heightOffset);
  }
  if (Status ok = checkHeights(v, file.string()); !ok) return ok.error();
  const vec2 spacing(params.spacing.x > 0.0f ? params.spacing.x : 30.0f, params.spacing.y > 0.0f ? params.spacing.y : 30.0f);
  return std::make_shared<HeightField>(resampleToPowerOfTwoPlusOne(spec.width, spec.height, v, spacing, file.string()));
}

Status writeHeightFieldPng(const HeightField& field, const std::filesystem::path& file, float lo, float hi) {
  const int n = field.size();
  std::vector<uint16_t> px(size_t(n) * size_t(n));
  for (size_t k = 0; k < px.size(); ++k)
    px[k] = uint16_t(std::lround(std::clamp((field.heights()[k] - lo) / (hi - lo), 0.0f, 1.0f) * 65535.0f));
  auto out = OIIO::ImageOutput::create(file.string());
  if (!out) return Error(file.string(), "", "cannot write this format: " + OIIO::geterror());
  OIIO::ImageSpec spec(n, n, 1, OIIO::TypeDesc::UINT16);
  if (!out->open(file.string(), spec) || !out->write_image(OIIO::TypeDesc::UINT16, px.data()))
    return Error(file.string(), "", "cannot write: " + out->geterror());
  out->close();
  return Ok{};
}

}  // namespace nimbus
