// Measuring the C-LOD against its promise (terrain_lod.h, docs/terrain.md):
// the screen error of every full-resolution sample in view against the
// emitted mesh above or below it, for tests and benchmarks. Also the
// cameras of issue 17's setting, the one libMini was measured on (the
// procedural 2049^2 field, 300 to 2000 m above the ground, 10 to 25
// degrees down, 1280x720, a 50 degree vertical field of view).
#pragma once

#include <cstdint>
#include <vector>

#include "nimbus/engine/view.h"
#include "nimbus/terrain/height_field.h"
#include "nimbus/terrain/terrain_lod.h"

namespace nimbus {

// The mesh's height at every sample it covers (terrain-local metres,
// j * N + i), NaN where it covers none (culled), by rasterising its
// triangles over the sample grid.
void meshHeightsAtSamples(const TerrainMesh& mesh, const HeightField& field, std::vector<float>& out);

// Screen errors in pixels, pooled: a histogram of 1/256 px bins up to 64 px
// (larger ones in the last bin) and the exact largest.
struct ScreenErrorHistogram {
  static constexpr float kBin = 1.0f / 256.0f;
  std::vector<uint64_t> bins = std::vector<uint64_t>(256 * 64, 0);
  uint64_t count = 0;
  float largest = 0.0f;
  void add(float pixels);
  // The q-quantile, rounded up to a bin's upper edge.
  float quantile(double q) const;
};

// Adds the error of each sample whose true position lies in `cam`'s image
// (terrain-local camera, in front of the near plane) and that the mesh
// covers (`meshHeights` from meshHeightsAtSamples): the projected length,
// in pixels, of the vertical segment from the sample to the mesh.
void addScreenErrors(const CameraView& cam, const HeightField& field, const std::vector<float>& meshHeights,
                     ScreenErrorHistogram& out);

// `count` cameras of issue 17's setting over `field` (terrain-local
// metres): altitudes evenly from 300 to 2000 m above the ground under them,
// over the middle half of the field, pitched 10 to 25 degrees down, random
// headings (a fixed seed); 1280x720, 50 degrees.
std::vector<CameraView> terrainEfficiencyCameras(const HeightField& field, int count = 20);

}  // namespace nimbus
