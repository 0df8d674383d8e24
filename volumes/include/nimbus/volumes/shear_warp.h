// Binary shear-warp (paper 000, Sec. 4.1): the fast preview renderer.
//
// For an orthographic view, the slices perpendicular to the principal axis
// c (the axis most parallel to the view) are sheared so that all viewing
// rays become parallel to c, composited into an intermediate image, and
// the intermediate image is warped (bilinearly) onto the final one.
//
// The binary part: a bit mask per principal axis with one bit per slice
// cell, set when the cell can be visible (the TF is non-zero somewhere in
// the value range of the cell's 4 in-slice corners, so the bilinear
// samples inside it are exactly covered; the thesis tests the corners'
// opacities, which misses non-monotone TFs). The mask is stored per
// intermediate-image column as 64-bit words along c, sheared per view; the
// first visible slice of a column is a count-leading/trailing-zeros away
// (the thesis's byte LUT, done by the CPU instruction), and alpha blending
// visits only the set bits: exact empty-space skipping.
//
// Incremental shear (Sec. 4.1.4): when the view turns a little, slices move
// by at most one cell; applyShear() then moves them with word-wide bit
// merges m = (m & ~s) | (m_neighbour & s) instead of rebuilding.
//
// Sampling: bilinear within slices, nearest slice along c (the paper's
// choice); opacity is corrected for the path length per slice.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/media/transfer_function.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

// An orthographic view of a volume, in its volume space (metres, centred).
struct OrthoView {
  vec3 direction{0.0f, 0.0f, -1.0f};  // unit, from the eye into the scene
  vec3 up{0.0f, 1.0f, 0.0f};
  float pixelSize = 0.001f;  // metres per final pixel
  int width = 256, height = 256;
  vec3 center{0.0f};  // volume-space point at the image centre
};

struct ShearWarpImage {
  int width = 0, height = 0;
  std::vector<vec3> color;    // associated (premultiplied) colour
  std::vector<float> alpha;   // opacity
  std::vector<float> depth;   // metres along the view from the image plane to the first visible sample; inf if none
  uint64_t samples = 0;       // slice samples classified (what the masks skip)
};

enum class ShearWarpShading { Blend, FirstHitShaded };

class BinaryShearWarp {
 public:
  // Builds the three masks (one per principal axis) for `tf`.
  BinaryShearWarp(std::shared_ptr<const VolumeGrid> grid, std::shared_ptr<const TransferFunction> tf,
                  float unitDistance);

  // Shears the mask for `view` (incrementally when it is close to the
  // current shear, else from scratch) and renders. `useMask` false composits
  // every slice (the reference for exact skipping). `termination`: early ray
  // termination transmittance (0 = off).
  ShearWarpImage render(const OrthoView& view, ShearWarpShading shading, bool useMask = true,
                        float termination = 1.0f / 256.0f);
  // The same view by ray casting (rays parallel to the view, samples where
  // they cross the slices, bilinear in the slice): what the shear-warp must
  // match up to the warp's resampling.
  ShearWarpImage rayCast(const OrthoView& view, ShearWarpShading shading) const;

  // The shear machinery, exposed for tests.
  struct Shear {
    int axis = 2;           // principal axis c
    bool frontIsLow = true; // the view travels towards +c: slice 0 is in front
    vec2 rate{0.0f};        // in-slice offset per slice, in cells: (d_a, d_b) / d_c
    std::vector<glm::ivec2> offset;  // per slice: floor(k * rate), the integer shear
    int width = 0, height = 0;       // intermediate image
    glm::ivec2 origin{0};            // intermediate (u, v) of base column (0, 0)
  };
  Shear shearFor(const vec3& directionIndex) const;
  // Sets the sheared mask to `target`: bit merges when every slice moves by
  // at most one cell per axis from the current shear (returns true), a full
  // rebuild otherwise (returns false).
  bool applyShear(const Shear& target);
  // The current sheared mask rebuilt from scratch, for comparison.
  std::vector<uint64_t> shearedFromScratch(const Shear& s) const;
  const std::vector<uint64_t>& shearedMask() const { return sheared_; }
  const Shear& currentShear() const { return current_; }
  int wordsPerColumn(int axis) const { return (dims(axis) + 63) / 64; }
  size_t setBits(int axis) const;

  // First set bit in front-to-back order of a column of `words` words, or -1.
  static int firstSlice(const uint64_t* column, int words, bool frontIsLow);

 private:
  int dims(int axis) const { return grid_->dims()[axis]; }
  glm::ivec3 axes(int c) const { return glm::ivec3(c, (c + 1) % 3, (c + 2) % 3); }
  float classify(float value, float length, vec3& color) const;
  vec3 shade(const glm::ivec3& ax, int k, float a, float b, const vec3& directionIndex) const;

  std::shared_ptr<const VolumeGrid> grid_;
  std::shared_ptr<const TransferFunction> tf_;
  float unitDistance_;
  // Base masks: per axis c, per (a, b) cell column, words along c.
  std::vector<uint64_t> base_[3];
  std::vector<uint64_t> sheared_;
  Shear current_;
  bool haveShear_ = false;
};

}  // namespace nimbus
