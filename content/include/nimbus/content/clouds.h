// Cloud fields for the Cloud component (volumes/cloud.h): a procedural
// cumulus generator and OpenVDB import / export.
//
// Lattice axes follow the engine: x east, y up, z south; dims are points
// per axis, 2^L k + 1 each (the paper's 513x513x65 field with its short
// axis vertical is dims [513, 65, 513] here).
#pragma once

#include <filesystem>
#include <memory>

#include "nimbus/clouds/cloud_field.h"
#include "nimbus/clouds/module.h"
#include "nimbus/engine/result.h"

namespace nimbus {

// Cumulus-like density: a low-frequency 2D weather map (where clouds are,
// scaled by `coverage`) times a height profile (flat bases, rounded tops,
// taller where the weather is denser), shaped by 3D Perlin fBm and inverted
// Worley cells (billows) and eroded at the edges by finer Worley noise. It
// fades to zero at the lattice's sides, so a cloud never ends in a wall.
// Deterministic: the same parameters give the same field on any thread count.
Result<std::shared_ptr<CloudField>> makeCumulusField(const ProceduralCloudParams& params);

// A float grid of a .vdb file, resampled trilinearly onto a C-LOD lattice
// covering its active voxels. The grid is the one named, else the one called
// "density", else the first fog volume, else the first float grid; the log
// says which, and what else the file holds. A level set (grid class) becomes
// density 1 inside the surface and 0 outside, ramped over one voxel. The longest
// axis gets maxCells cells (or the lattice takes cellSize metres per cell),
// the other axes are rounded up to a multiple of the root size, the data
// centred in them. Negative and non-finite values become 0.
Result<std::shared_ptr<CloudField>> importVdbCloud(const std::filesystem::path& file, const VdbImportParams& params);

// Writes a field's density as a float grid named "density" (voxel size =
// cell size), for other tools and for tests.
Status writeVdbCloud(const CloudField& field, const std::filesystem::path& file);

}  // namespace nimbus
