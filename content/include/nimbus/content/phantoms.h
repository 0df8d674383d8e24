// Procedural phantoms with known answers, for tests and as defaults. Each
// fills an n^3 grid over [-1, 1]^3 in index space (spacing 2/(n-1) of
// `sizeMetres` / 2, so the grid is `sizeMetres` wide).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "nimbus/engine/result.h"
#include "nimbus/volumes/series_store.h"
#include "nimbus/volumes/trle.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

// 1 - |p| / radius: 1 at the centre, 0 on the sphere of `radius` (in the
// [-1, 1] cube), negative outside; its gradient is -p/(|p| radius).
std::shared_ptr<VolumeGrid> makeSpherePhantom(int n, float radius = 0.6f, float sizeMetres = 0.2f);
// Torus around the z axis: tube - distance to the ring of radius `ring`.
std::shared_ptr<VolumeGrid> makeTorusPhantom(int n, float ring = 0.55f, float tube = 0.25f, float sizeMetres = 0.2f);
// Marschner and Lobb (1994): f_M = 6, alpha = 0.25, values in [0, 1].
std::shared_ptr<VolumeGrid> makeMarschnerLobb(int n, float sizeMetres = 0.2f);
double marschnerLobb(double x, double y, double z);
// 3D Shepp-Logan head (the ellipsoids of Kak and Slaney, additive densities in [0, 1]).
std::shared_ptr<VolumeGrid> makeSheppLogan(int n, float sizeMetres = 0.2f);
// A linear ramp a.x + b.y + c.z (a test field whose gradient is exact).
std::shared_ptr<VolumeGrid> makeLinearField(int n, const vec3& gradient, float sizeMetres = 0.2f);

// A temporal-bone-like CT phantom of paper 002's size (256 x 256 x 128
// voxels of 0.3 mm, 8-bit values): soft tissue (about 60) around a block
// of bone (about 220) riddled with mastoid air cells (about 10, a few
// hundred small spheres placed by a fixed seed) and crossed by a canal;
// air (0) outside. The live-edit tests and benchmarks carve it.
std::shared_ptr<VolumeGrid> makeTemporalBonePhantom(glm::ivec3 dims = glm::ivec3(256, 256, 128), float spacingMetres = 0.0003f);

// Paper 003's time-varying phantoms, as 8-bit series (values 0 to 255, 0
// empty), each frame made and encoded in turn (one frame in memory):
//  - Fireball: a sphere of radius 0.8 whose values ripple in time and
//    freeze layer by layer from the outside in (the shell at radius r stops
//    changing at frame ceil(frames x (1 - r / 0.8))); 100^3 and 10 frames
//    in the paper.
//  - Movingball: a ball of radius 0.25 and constant value 200 moving from
//    x = -0.5 to x = 0.5 over the series (512^3 and 100 frames in the paper).
Result<std::shared_ptr<const TrleSeries>> makeFireballSeries(int n = 100, int frames = 10, float sizeMetres = 0.2f);
Result<std::shared_ptr<const TrleSeries>> makeMovingballSeries(int n = 128, int frames = 100, float sizeMetres = 0.2f);
// A growing lesion, the changing modality of the multimodal scene (issue
// 15's real-data case, over Colin27): an enhancing rim (220) whose radius
// grows from 0.3 to 0.8 over the series around a core whose value washes
// in as contrast does (40 + 120 (1 - exp(-f / 6))), in a lobed shape; 0
// outside. Each frame changes the rim's shell and the core.
Result<std::shared_ptr<const TrleSeries>> makeLesionSeries(int n = 64, int frames = 20, float sizeMetres = 0.06f);
std::vector<std::string> seriesPhantomNames();  // "fireball", "movingball", "lesion"
Result<std::shared_ptr<const TrleSeries>> makeSeriesPhantom(const std::string& name, int n, int frames);
// The frames of a series phantom fed to `encoder` (an out-of-core store:
// up to 2^35 voxel-frames, progress logged every 10 frames).
Status encodeSeriesPhantom(const std::string& name, int n, int frames, SeriesEncoder& encoder);

std::vector<std::string> phantomNames();  // "sphere", "torus", "marschner-lobb", "shepp-logan", "temporal-bone"
Result<std::shared_ptr<VolumeGrid>> makePhantom(const std::string& name, int n);

}  // namespace nimbus
