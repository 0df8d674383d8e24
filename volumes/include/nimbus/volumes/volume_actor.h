// The VolumeActor component: a regular grid placed in the scene by the
// entity's Transform, with a transfer function and a render mode. Plain
// data; the volumes systems derive what rendering needs (tables, gradients,
// bricks, codes) on first use and share it between actors and frames.
#pragma once

#include <memory>
#include <optional>
#include <utility>
#include <string>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/media/transfer_function.h"
#include "nimbus/volumes/erosion.h"
#include "nimbus/volumes/trle.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

enum class VolumeRenderMode {
  Dvr,         // emission-absorption ray casting (classification below)
  Isosurface,  // shaded isosurfaces only
  Mixed,       // isosurfaces inside semi-transparent DVR
  Mip,         // maximum intensity projection
  Lmip,        // local MIP: the first local maximum above lmipThreshold
  Bubble,      // the bubble model of paper 000
  ShearWarp,   // binary shear-warp preview (paper 000, parallel projection)
  IsoVisible,  // isosurface display from visibility-preprocessed voxels (000)
};

enum class Classification {
  PreintegratedExact,  // self-attenuated pre-integration table (001)
  PreintegratedFast,   // Eqs. 8-10 of 001
  PostClassified,      // sample, classify, opacity-corrected for the step
};

enum class GradientEstimator {
  CentralDifferences,
  Regression3,  // 4D linear regression over the 3^3 neighbourhood (000, Sec. 4.4)
  Regression5,  // ... over 5^3
};

// Where shading's gradient comes from.
enum class ShadingGradient {
  Precomputed,  // a gradient volume built once from the data (gradient estimator above); static data
  LiveCentral,  // central differences of the data at each sample, on the fly (6 more samples): no gradient volume
  LiveOpacity,  // paper 002: forward differences of the classified opacity (3 more samples and opacity
                // lookups) and the paper's two-branch, un-normalised model (Eq. 4); no gradient volume
};

struct Isosurface {
  float value = 0.5f;
  vec3 color{0.9f};
  float opacity = 1.0f;  // of the surface layer
};

struct CuttingPlane {
  vec3 normal{1.0f, 0.0f, 0.0f};  // volume space; the half-space dot(n, p) > offset is cut away
  float offset = 0.0f;            // metres, volume space
};

// Paper 003, Sec. 5.1: which samples of a ray the T-Buffer predicts from
// and casts (temporal_buffer.h).
enum class TemporalLeaping : uint8_t {
  Box,        // SL1: the whole ray in the grid; a change of any voxel it reads counts
  Intervals,  // SL2: per pixel, the span of bricks visible at some frame (found once per view and
              // transfer function); a change of any voxel in it counts
  Runtime,    // SL3: the span of bricks visible at this frame or later, found at every cast; only
              // changes that are visible before or after count
};

struct VolumeActor {
  static constexpr const char* kName = "volumeActor";

  std::shared_ptr<const VolumeGrid> grid;
  std::shared_ptr<const TransferFunction> transferFunction;
  VolumeRenderMode mode = VolumeRenderMode::Dvr;
  Classification classification = Classification::PreintegratedExact;

  // Accuracy knobs.
  float stepVoxels = 1.0f;        // ray step in units of the smallest voxel size (pre-integration needs few)
  int tableResolution = 256;      // pre-integration table nodes per axis
  int exactSubdivisions = 4;      // pieces per node interval of the exact table
  float terminationTransmittance = 1.0f / 512.0f;  // early ray termination; 0 disables
  bool emptySpaceSkipping = true;

  // Appearance.
  float unitDistance = 0.0f;      // metres for the TF's unit opacity; 0: one voxel (smallest spacing x scale)
  float emission = 1.0f;          // brightness of unshaded DVR (self-lit)
  bool shading = false;           // Lambert + Blinn-Phong lighting of DVR by the scene's sun and sky
  GradientEstimator gradient = GradientEstimator::CentralDifferences;
  // The gradient volume of central differences in 16-bit components: half
  // its memory, each component within half of the value range / 32767 of
  // its float (gradients.h); false: floats. The regression's are floats.
  bool packedGradients = true;
  float regressionBlend = 0.5f;   // w1 of the regression interpolation f = w1 f1 + (1 - w1) f2; 1 = trilinear
  float specular = 0.3f;          // Blinn-Phong, exponent 16 (001)
  ShadingGradient shadingGradient = ShadingGradient::Precomputed;  // editable actors: never Precomputed
  bool headlight = false;         // paper 002: the direct light along the view axis, not from the sun
  bool approximateSqrt = false;   // paper 002's faithful mode: |g| by its Taylor polynomial 3/8 + 3x/4 - x^2/8 (x = |g|^2)
  std::vector<Isosurface> isosurfaces;
  float lmipThreshold = 0.5f;     // data value
  // kappa: opacity per voxel step per unit of gradient magnitude, the
  // gradient measured in data ranges per voxel (|grad| / (max - min)), so
  // it does not depend on the data's units (000 Eq. 4.20, normalised).
  float bubbleOpacity = 0.05f;
  bool bubbleIsosurface = true;   // the combined model: an opaque shaded isosurface at isosurfaces[0]
  std::vector<CuttingPlane> cuttingPlanes;  // DVR modes clip the ray; iso-visible draws the cut face
  // Paper 003's selection, per modality: only samples whose value lies in
  // selectValues (data units; the transfer function is zero outside) and
  // whose position lies in selectRegion (volume space, metres, as the
  // cutting planes; the ray is clipped to it) are composited.
  std::optional<std::pair<float, float>> selectValues;
  std::optional<Aabb> selectRegion;
  float roiThreshold = 0.0f;  // iso-visible: the cut face shows the data where it exceeds this

  // Live editing (erosion.h, paper 002): the tool's queue, whose grid is
  // `grid`; null for a static actor. The value range the tables span:
  // fixed when the actor is made editable (the data's range then), so that
  // an edit never rebuilds them; unset, the grid's current range.
  std::shared_ptr<VolumeEdits> edits;
  std::optional<std::pair<float, float>> valueRange;
  std::shared_ptr<const ErosionPath> erosionPath;  // a scripted tool, driven by scene time (needs edits)

  // Time-varying data (trle.h, paper 003): the series played against
  // scene time, whose grid is `grid`; null for a static actor. Its
  // valueRange is the series' range, fixed, so a new frame never rebuilds
  // the tables.
  std::shared_ptr<SeriesPlayer> series;
  // Paper 003's T-Buffer (temporal_buffer.h) for a series under a still
  // view: only pixels whose predicted next change has come are cast again.
  bool temporalBuffer = true;
  TemporalLeaping temporalLeaping = TemporalLeaping::Runtime;
  // A static actor keeps its answers in a T-Buffer while the view (and its
  // grid's version) stays the same: nothing changes, so a kept pixel holds
  // until the view does. Off by default; the static modality of a
  // time-varying scene wants it (builtin:multimodal's head). Not for
  // editable actors, whose grid changes as they are edited.
  bool stillViewBuffer = false;
  // The low-coherence fallback: when a frame recasts at least this fraction
  // of the pixels the buffer answers, the next frames cast every pixel
  // without it (and it probes again later); 1 (or more): never.
  float temporalFallback = 0.9f;
  // Batch ("Simul", paper 003 Sec. 5.2): a pixel cast under a still view
  // computes its answers for the rest of the series at once (reading the
  // series at each of its predicted changes), so later frames cast
  // nothing. For DVR with a table, unshaded or with live gradients, and a
  // series held in memory; other actors play frame by frame.
  bool temporalBatch = false;
};

// Makes `actor` editable: its grid becomes its own copy (edits must not
// reach other actors sharing the data), its value range is fixed at the
// data's, and edits move values towards `emptyValue` (default: the data's
// minimum, air).
void makeEditable(VolumeActor& actor, std::optional<float> emptyValue = std::nullopt);

// Makes `actor` time-varying: it plays `series` at `framesPerSecond`
// (looped, or held at its last frame), its grid the player's, its value
// range the series'. False (the actor unchanged) when frame 0 cannot be
// decoded (the memory limit).
bool playSeries(VolumeActor& actor, std::shared_ptr<const VolumeSeries> series, double framesPerSecond, bool loop);

}  // namespace nimbus
