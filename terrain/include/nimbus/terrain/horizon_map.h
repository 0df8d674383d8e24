// A height field's horizon towards the sun, for terrain shadows without
// shadow rays (horizon mapping, Max 1988, "Horizon mapping: shadows for
// bump-mapped surfaces"; here for one sun direction, over the whole field).
//
// The map is a grid laid along the sun's azimuth: lines running towards
// the sun, one sample spacing apart, each a row of points one spacing
// apart. For each point it holds the horizon's tangent: the steepest rise
// (h(q) - h(p)) / |q - p| from the point's height to any point q of the
// field ahead of it on its line, heights bilinear in the full-resolution
// samples. The sun is visible where its elevation's tangent is above the
// horizon's. Each line is one pass from its sunward end keeping the upper
// convex hull of the profile ahead (a monotone-chain scan): the horizon of
// a point is its tangent to that hull, O(1) amortised a point; a 2049^2
// field takes about 8 M points.
//
// Error, against shadow rays on the rendered mesh: the map sees the
// full-resolution field, the rays the C-LOD mesh (within its pixel budget),
// so the two differ where a shadow's edge falls, by up to about a sample
// spacing from the interpolation and by the mesh's own error. Lookups
// interpolate the tangent bilinearly, so edges are placed between samples.
// docs/terrain.md, "Shadows from a horizon map", has the measured error and
// time; the knob is `terrain.shadows`.
#pragma once

#include <cstddef>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/terrain/height_field.h"

namespace nimbus {

class HorizonMap {
 public:
  // `directionToSun` unit, world = the field's local axes (x along i, z
  // along j, y up). Parallel over lines; the result does not depend on the
  // thread count.
  static HorizonMap build(const HeightField& field, const vec3& directionToSun);
  // The grid build() makes (points along the azimuth, lines), to check its
  // memory first; 0 x 0 for a sun straight up.
  static glm::ivec2 gridSizeFor(const HeightField& field, const vec3& directionToSun);

  // The horizon's tangent at field-local (x, z) metres (x = i spacing.x),
  // bilinear among the grid points around it that lie on the field;
  // kNoHorizon where nothing of the field lies ahead.
  float tangent(float x, float z) const;
  bool sunVisible(float x, float z) const { return overhead_ || tanSun_ > tangent(x, z); }

  const vec3& directionToSun() const { return sun_; }
  glm::ivec2 gridSize() const { return {grid_.nu, grid_.nv}; }  // points along the azimuth, lines
  size_t bytes() const { return tangent_.size() * sizeof(float); }

  // Below any real tangent: nothing ahead (or off the field).
  static constexpr float kNoHorizon = -1e30f;

  // The horizon tangent at one grid point (line iv, point iu) and its
  // field-local position, for tests.
  float at(int iu, int iv) const { return tangent_[size_t(iv) * size_t(grid_.nu) + size_t(iu)]; }
  vec2 position(int iu, int iv) const { return grid_.position(iu, iv); }
  float step() const { return grid_.step; }

 private:
  // The grid's frame: point iu of line iv lies at u = u0 + iu step along
  // the azimuth and v = v0 + iv step across it.
  struct Grid {
    vec2 along{1.0f, 0.0f}, across{0.0f, 1.0f};  // unit; along points towards the sun's azimuth
    float step = 1.0f, u0 = 0.0f, v0 = 0.0f;
    int nu = 0, nv = 0;
    vec2 position(int iu, int iv) const { return (u0 + float(iu) * step) * along + (v0 + float(iv) * step) * across; }
  };
  // The grid for a sun direction; false for a sun straight up.
  static bool gridFor(const HeightField& field, const vec3& directionToSun, Grid& grid);

  vec3 sun_{0.0f, 1.0f, 0.0f};
  bool overhead_ = true;  // the sun straight up: nothing shadows
  float tanSun_ = 0.0f;
  Grid grid_;
  std::vector<float> tangent_;  // grid_.nv lines of grid_.nu points
};

}  // namespace nimbus
