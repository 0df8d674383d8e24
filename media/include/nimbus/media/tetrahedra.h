// Tetrahedra: the 5-tetrahedron cube decomposition of the C-LOD octree
// (paper 004, Sec. 2.1), ray integration through tetrahedra, and the
// software projected-tetrahedra renderer (Shirley-Tuchman) shared by clouds
// and ground fog.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/medium.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/engine/view.h"
#include "nimbus/media/preintegration.h"
#include "nimbus/media/projection_resolution.h"

namespace nimbus {

// ---------------------------------------------------------------- cubes
// Cube corners are numbered c = x + 2y + 4z. Parity p = (i + j + k) mod 2 of
// a node's index at its level picks the variant: the central tetrahedron
// holds the corners of even bit count for p = 0 and of odd bit count for
// p = 1, so same-level neighbours (opposite parity) use the same diagonal
// on their shared face. The four corner tetrahedra each hold one of the
// remaining corners and its three neighbours.
namespace cube {

// Corners of the central tetrahedron for a parity.
const int* centralCorners(int parity);
// The four corners that own a corner tetrahedron.
const int* cornerTetCorners(int parity);
// The corner tetrahedra's vertices: the corner, then its x, y, z neighbours.
void cornerTet(int corner, int out[4]);
// The value of the cube's piecewise-linear field at local u in [0, 1]^3.
float evaluate(const float values[8], int parity, const vec3& u);
// Which of the 5 tetrahedra holds u: 0..3 a corner tetrahedron (index into
// cornerTetCorners), 4 the central one.
int tetOf(int parity, const vec3& u);

// The ray u(t) = origin + t dir (local cube coordinates) over [t0, t1]
// inside the cube, split at the boundaries between its tetrahedra: up to 5
// pieces [ta, tb] in order, each with the tetrahedron it crosses.
struct Piece {
  float t0, t1;
  int tet;
};
int splitRay(int parity, const vec3& origin, const vec3& dir, float t0, float t1, Piece out[5]);

}  // namespace cube

// ---------------------------------------------------------------- tetrahedra
// A vertex of a tetrahedron for pre-integrated rendering: the table scalar s
// (what the transfer function classifies) and a length scale k (the
// segment's length is multiplied by the mean of k along it: the clouds'
// l' = l f / f_max of 004 Sec. 5.1; 1 for plain media), and the share of
// the sun that reaches it (sun_visibility.h; 1 unshadowed), which a
// ProjectionLight may use.
struct TetVertex {
  vec3 position{0.0f};
  float s = 0.0f;
  float k = 1.0f;
  float sun = 1.0f;
};

struct Tetrahedron {
  TetVertex v[4];
};

// A frame's tetrahedra built in parallel (a medium's cells or prisms, each
// emitting a few): emit(i, run) appends item i's tetrahedra to `run`, for
// each i in [0, count), in runs of kGrain items, each run into its own
// buffer; then the runs are copied into `out` in item order, or with
// `reversed` as that whole sequence reversed. The same tetrahedra in the
// same order as one serial loop (then std::reverse) gives, on any thread
// count. The buffers are kept from frame to frame (one frame at a time).
struct TetrahedraRuns {
  static constexpr int kGrain = 256;
  std::vector<std::vector<Tetrahedron>> runs;
  std::vector<size_t> offsets;  // per run + 1: where it starts in `out`

  template <class Emit>
  void gather(int count, bool reversed, std::vector<Tetrahedron>& out, const Emit& emit) {
    const int n = (count + kGrain - 1) / kGrain;
    if (runs.size() < size_t(n)) runs.resize(size_t(n));
    parallelFor(0, n, 1, [&](IndexRange r) {
      for (int k = r.begin(); k != r.end(); ++k) {
        std::vector<Tetrahedron>& run = runs[size_t(k)];
        run.clear();
        const int last = std::min(count, (k + 1) * kGrain);
        for (int i = k * kGrain; i != last; ++i) emit(i, run);
      }
    });
    offsets.assign(size_t(n) + 1, 0);
    for (int k = 0; k < n; ++k) offsets[size_t(k) + 1] = offsets[size_t(k)] + runs[size_t(k)].size();
    const size_t total = offsets[size_t(n)];
    out.resize(total);
    parallelFor(0, n, 1, [&](IndexRange r) {
      for (int k = r.begin(); k != r.end(); ++k) {
        const std::vector<Tetrahedron>& run = runs[size_t(k)];
        if (reversed)  // run k, reversed, ends where the runs before it begin (counted from the back)
          std::reverse_copy(run.begin(), run.end(), out.begin() + std::ptrdiff_t(total - offsets[size_t(k) + 1]));
        else
          std::copy(run.begin(), run.end(), out.begin() + std::ptrdiff_t(offsets[size_t(k)]));
      }
    });
  }
};

// The ray's passage through a tetrahedron: [tEnter, tExit] and the linear
// attributes at both ends. False when it misses (or only grazes) it.
struct TetCrossing {
  float tEnter, tExit;
  float sFront, sBack, kFront, kBack;
  float sunFront = 1.0f, sunBack = 1.0f;
};
bool crossTetrahedron(const Tetrahedron& tet, const Ray& ray, float tMin, float tMax, TetCrossing& out);

// Splits a tetrahedron by the plane dot(n, p) = d and keeps the part with
// dot(n, p) >= d, as 0, 1 or 3 tetrahedra (a tetrahedron and a prism, or
// two prisms, of which the kept one; prisms split into 3 tetrahedra; 004
// Sec. 4.3). Attributes are interpolated linearly on cut edges.
void clipTetrahedron(const Tetrahedron& tet, const vec3& n, float d, std::vector<Tetrahedron>& out);

// ---------------------------------------------------------------- projection
// Per-pixel result of projected tetrahedra, composited front to back: the
// associated colour and optical depth of everything projected onto the
// pixel, the transmittance so far, and the range of distances along the
// pixel's ray it came from.
struct ProjectionBuffer {
  int width = 0, height = 0;
  std::vector<vec3> color;
  std::vector<float> opticalDepth;
  std::vector<float> transmittance;
  std::vector<float> tNear, tFar;  // +inf / -inf where nothing absorbing was drawn
  void reset(int w, int h);
  // The pixel's result as one medium segment [tNear, tFar] within
  // [tMin, tMax], its colour times `radianceScale` (how projecting media
  // answer Medium::segments()). In a reduced buffer (below) `ray` is a pixel
  // of the full image and tMax its surface depth: the answer is upsampled,
  // and false means the buffer cannot answer this pixel (no coarse pixel
  // around it saw its surface): the medium answers it from its geometry.
  // `bounds` (reduced only): the medium's; a ray that misses them gets
  // nothing, and the segment stays inside them.
  bool segment(const PixelRay& ray, float tMin, float tMax, const vec3& radianceScale,
               std::vector<MediumSegment>& out, const Aabb* bounds = nullptr) const;

  // Reduced resolution (projectTetrahedra with a ProjectionResolution
  // other than Full): the buffer holds the pixels of a view `factor` times
  // coarser per axis, with tNear and tFar as depths along the view axis,
  // and `surfaceZ`, the view depth each coarse pixel was clipped at: where
  // its ray meets the surfaces, interpolated from the 4 full pixels around
  // it where they agree, else the nearest of them.
  //
  // Depth-aware upsampling: a full pixel takes the bilinear mix of those of
  // the 4 coarse pixels around its ray whose surfaceZ is within
  // `kUpsampleDepthTolerance` of its own surface depth (relative; sky
  // matches sky), their weights renormalised, carried from their
  // interpolated surface depth to the pixel's (endSigma, endColor). Where
  // none is (at a silhouette, the pixel of a surface thinner than a coarse
  // pixel) the medium crosses its tetrahedra along the pixel's ray instead,
  // as for overlaps: edges are exact, the smooth inside is interpolated.
  int factor = 1;
  int fullWidth = 0, fullHeight = 0;
  vec2 fullSubpixel{0.5f};
  vec3 forward{0.0f, 0.0f, -1.0f};
  std::vector<float> surfaceZ;
  // Front to back only: the extinction (per metre) and colour (per unit
  // opacity) of each coarse pixel's farthest stretch (0 where none). Where
  // that stretch ends at the coarse pixel's surface (tFar within the
  // tolerance of surfaceZ), upsampling carries the answer on with them.
  std::vector<float> endSigma;
  std::vector<vec3> endColor;
  // exp(-opticalDepth) in double where endSigma > 0 (else unset): what the
  // carry multiplies, computed once per coarse pixel instead of per tap.
  std::vector<double> endTransmittance;
  static constexpr float kUpsampleDepthTolerance = 0.2f;
  // The coarse pixels and weights a full pixel (x, y) whose surface lies at
  // view depth z takes (count 0 to 4; weights sum to 1).
  struct Taps {
    int count = 0;
    uint32_t index[4];
    float weight[4];
  };
  Taps taps(int x, int y, float z) const;
  // The coarse pixel coordinates of full image position (px, py): its
  // bilinear footprint is floor(c - 0.5) and the next.
  vec2 coarsePosition(float px, float py) const;
};


struct ProjectionStats {
  uint64_t tetrahedra = 0;  // projected (after near-plane clipping)
  uint64_t clipped = 0;     // extra tetrahedra made by near-plane clipping
  uint64_t triangles = 0;
  uint64_t fragments = 0;   // table lookups
  uint64_t terminated = 0;  // fragments (of triangles drawn) skipped because their pixel was already opaque
  uint64_t sunSampled = 0;  // fragments that asked the SunVisibility (ProjectionLight)
  // Triangles skipped whole because every pixel their box may touch in a
  // tile was already opaque (front to back with a termination threshold):
  // their fragments would all have been terminated.
  uint64_t occludedTriangles = 0;
  double setupMilliseconds = 0.0;   // clipping, classification, splitting and binning (in parallel runs)
  double rasterMilliseconds = 0.0;  // the parallel tile loop
};

// Shirley-Tuchman projection in software: each tetrahedron's projection is
// classified (one vertex inside the others' triangle, or two crossing
// edges), split into 3 or 4 triangles around its thick vertex, where the
// front and back scalars and the thickness are computed along the eye ray;
// silhouette vertices have zero thickness. Triangles are rasterised with
// those attributes interpolated linearly in screen space, each fragment
// looks up the 3D table with (s_front, s_back, thickness x mean k), and
// fragments are composited front to back in the given (visibility) order.
// Early termination: a pixel whose transmittance has fallen below
// `terminationTransmittance` takes no more fragments, and a screen tile
// whose pixels all have skips its remaining triangles (0 disables).
// Fragments are clipped at the surface depth (distance along the ray, per
// pixel, or nullptr for none): a fragment behind it is dropped, one that
// reaches it is shortened. Tetrahedra crossing the near plane are clipped
// volumetrically first. Screen tiles run in parallel; the result does not
// depend on the thread count.
//
// `scratch` keeps the triangle and bin storage between calls: reusing one
// across frames avoids re-allocating (and page-faulting) tens of MB a frame.
struct ProjectionScratch {
  ProjectionScratch();
  ~ProjectionScratch();
  // Tests: false takes every triangle through the per-fragment opacity
  // test instead of skipping those whose pixels are all opaque (the same
  // image; ProjectionStats::occludedTriangles counts what the skip saves).
  void setSkipOccludedTriangles(bool on);
  struct Impl;
  std::unique_ptr<Impl> impl;
};
//
// Blending. FrontToBack composites in the given order ("under"). Emissive
// is the sort-free model of 004 Sec. 6 (Eq. 10, I' = e + (1 - e) I): since
// 1 - I' = (1 - e)(1 - I), it amounts to summing optical depth per pixel,
// which is independent of the order; we also sum optical depth x the
// fragment's colour, and a pixel's colour is that weighted mean colour
// times 1 - exp(-sum). Exact for media of one colour; no early termination.
enum class ProjectionBlend { FrontToBack, Emissive };
// Sunlight inside the medium (sun_visibility.h): a fragment's colour is
// multiplied by constant + perSun x v, so a medium lit by sky (constant)
// and sun (perSun, both relative to its radianceScale) shows the shadows of
// what stands between it and the sun. v is the mean of the vertices' `sun`
// at the fragment's front and back (interpolated like s), or with `sun` set,
// the mean visibility at ceil(length / spacing) points spread evenly along
// the fragment, at most maxSamples: for every fragment, or with edgesOnly
// for the fragments of tetrahedra whose vertices' `sun` differ by more than
// edgeThreshold (a shadow's edge crosses them; the others interpolate).
// Null: colours are the table's.
struct ProjectionLight {
  const SunVisibility* sun = nullptr;  // null: from the vertices
  const Medium* self = nullptr;
  vec3 constant{1.0f};
  vec3 perSun{0.0f};
  float spacing = 1.0f;  // metres between samples along a fragment
  int maxSamples = 4;
  bool edgesOnly = false;
  float edgeThreshold = 0.01f;
  // The mean visibility over [t, t + length] of `ray`.
  float meanVisibility(const Ray& ray, float t, float length) const;
  // meanVisibility for the lanes k in `lanes` of 8 rays from `origin` along
  // (dx[k], dy[k], dz[k]), into out[k]: the same bits, the samples asked 8 at
  // a time (SunVisibility::visibility8).
  void meanVisibility8(const vec3& origin, const float dx[8], const float dy[8], const float dz[8], const float t[8],
                       const float length[8], unsigned lanes, float out[8]) const;
};
ProjectionStats projectTetrahedra(const CameraView& view, std::span<const Tetrahedron> frontToBack,
                                  const PreintegrationTable3D& table, const float* surfaceDepth,
                                  ProjectionBuffer& out, float terminationTransmittance = 0.0f,
                                  ProjectionScratch* scratch = nullptr,
                                  ProjectionBlend blend = ProjectionBlend::FrontToBack,
                                  const ProjectionLight* light = nullptr);

// The same at a reduced resolution: the tetrahedra are projected onto the
// view made `resolution` times coarser per axis (same eye, same centre,
// pixels `resolution` times larger; the coarse image covers the full one,
// with at most half a coarse pixel more on each side), clipped at the
// nearest surface each coarse pixel covers, and `out` answers the full
// image's pixels by upsampling (ProjectionBuffer). Full: projectTetrahedra.
ProjectionStats projectTetrahedra(ProjectionResolution resolution, const CameraView& view,
                                  std::span<const Tetrahedron> frontToBack, const PreintegrationTable3D& table,
                                  const float* surfaceDepth, ProjectionBuffer& out, float terminationTransmittance,
                                  ProjectionScratch* scratch, ProjectionBlend blend, const ProjectionLight* light);

}  // namespace nimbus
