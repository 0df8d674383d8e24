// Height fields for the terrain: the procedural default and files.
#pragma once

#include <filesystem>
#include <memory>

#include "nimbus/engine/result.h"
#include "nimbus/terrain/height_field.h"
#include "nimbus/terrain/module.h"

namespace nimbus {

// Seeded, deterministic mountains: a domain-warped ridged multifractal (sharp
// crests) over fBm hills, with valleys flattened by a power curve (the
// look of eroded ranges, not a simulation of erosion). `height` is the
// range from the lowest to the highest sample; parallel, deterministic.
Result<std::shared_ptr<HeightField>> makeProceduralTerrain(const ProceduralTerrainParams& params);

// 16-bit PNG through OpenImageIO; GeoTIFF, ESRI ASCII grids (.asc) and the
// other DEMs GDAL reads (.tif, .tiff, .dem, .img, .vrt) through GDAL, with
// nodata as voids and the spacing from the georeferencing (metres from the
// CRS's units, or degrees at the raster's latitude); and SRTM .hgt tiles
// (big-endian int16, 1201^2 or 3601^2; voids filled smoothly; east-west
// spacing shrunk by cos(latitude), the latitude from the file name).
// Integer samples are in stored units (times heightScale), floats in metres.
// Sizes other than 2^n + 1 are resampled, each axis keeping its extent (height_field.h).
Result<std::shared_ptr<HeightField>> loadHeightField(const std::filesystem::path& file, const HeightFileParams& params);

// Writes a height field as a 16-bit PNG (values mapped linearly from
// [lo, hi] to 0..65535), for tests and for exporting the procedural terrain.
Status writeHeightFieldPng(const HeightField& field, const std::filesystem::path& file, float lo, float hi);

}  // namespace nimbus
