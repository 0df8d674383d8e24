// Volume files into VolumeGrids. Every failure is an error naming the file
// (and the header field where there is one); sizes are checked against the
// file before anything is allocated, and absurd sizes are refused.
//
// - NIfTI-1 (.nii, .nii.gz, .hdr/.img) through niftilib: uint8, int8, int16,
//   uint16, int32, float32, float64, with scl_slope/scl_inter applied and
//   spacing converted to metres from xyzt_units (mm when unset).
// - NRRD (.nrrd with attached data, .nhdr with a detached data file):
//   encodings raw and gzip; types uchar/char, short/ushort, int/uint, float,
//   double; endian little/big; spacing from "spacings" or "space directions"
//   (taken as mm, as NRRD's medical users write them).
// Every grid comes out in one anatomical frame, RAS: index x toward the
// subject's right, y anterior, z superior. A file stored otherwise is
// reordered on load (axis flips and permutations, from NIfTI's sform, else
// its qform; from NRRD's "space" and "space directions"), and the log says
// so. Oblique orientations snap to the nearest axes, with a warning. A
// NIfTI file with neither form, or a NRRD with no directions, is taken as RAS.
// - Raw with a JSON sidecar (.json): {"file": "head.raw", "dims": [x, y, z],
//   "type": "uint8"|"uint16"|"int16"|"float32", "endian": "little"|"big",
//   "spacing": [x, y, z], "units": "mm"|"m", "headerBytes": 0}.
// NaN and infinite voxels are replaced by the finite bounds of the data and
// reported through the log.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/result.h"
#include "nimbus/volumes/module.h"
#include "nimbus/volumes/trle.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

// By extension (.nii, .nii.gz, .hdr, .nrrd, .nhdr, .json).
Result<std::shared_ptr<VolumeGrid>> loadVolume(const std::filesystem::path& file);
Result<std::shared_ptr<VolumeGrid>> loadNifti(const std::filesystem::path& file);
// Every volume of a 4D NIfTI file (dim[4] of them, one after the other; a
// 3D file is one), read in one pass and handed to fn in order (fn's error
// stops the read and is returned).
Status readNiftiVolumes(const std::filesystem::path& file, bool all,
                        const std::function<Status(std::shared_ptr<VolumeGrid> grid, int index, int count)>& fn);
Result<std::shared_ptr<VolumeGrid>> loadNrrd(const std::filesystem::path& file);
Result<std::shared_ptr<VolumeGrid>> loadRawWithSidecar(const std::filesystem::path& sidecar);

// Writers for tests and tools: NRRD (raw or gzip) and raw + sidecar, float32 or uint8/uint16.
Status writeNrrd(const VolumeGrid& grid, const std::filesystem::path& file, bool gzip, VoxelType type);
Status writeRawWithSidecar(const VolumeGrid& grid, const std::filesystem::path& sidecar, VoxelType type);

// What a scene's "volume" names: a file (relative to baseDir), "phantom:<name>"
// or "phantom:<name>:<n>" (n^3 voxels, default 64), or "mricron:<file>" (a
// template of Debian's mricron-data). Plugs into registerVolumesComponents.
Result<std::shared_ptr<VolumeGrid>> openVolumeSource(const std::string& spec, const std::filesystem::path& baseDir);
// A time-varying actor's series (volumes/module.h SeriesSpec): a series
// phantom, or the files of a numbered pattern ("%d" or "%0Nd", once; "%%"
// for a percent sign) from `first`, `frames` of them, each loaded as a
// volume and encoded in turn (one frame in memory besides the encoding).
// A missing or unreadable frame, or one of another size, spacing or type
// than the first, is an error naming its file. With `outOfCore`, the frames
// go to a store on disk (series_store.h), reused while the source (the spec,
// its files' sizes and times) is the same, and the series streams from it.
Result<std::shared_ptr<const VolumeSeries>> openSeriesSource(const SeriesSpec& spec, const std::filesystem::path& baseDir);
// The file name for number n of a pattern, or an error for a pattern
// without exactly one integer conversion.
Result<std::string> formatFramePattern(const std::string& pattern, int n);

// The MRI volumes of Debian's mricron-data, when that package is installed.
std::filesystem::path mricronTemplate(const std::string& name);  // e.g. "ch2.nii.gz"; empty when absent
std::vector<std::string> mricronTemplates();  // the file names installed, sorted

}  // namespace nimbus
