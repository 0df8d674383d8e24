// Precomputed sun shadows a surface casts on itself (a terrain's horizon
// map, terrain/horizon_map.h), in place of the shadow rays the surface pass
// would trace against it.
//
// Contract. The draws that carry a SunHorizon (all the same object: one
// surface, say one terrain's tiles) are left out of the scene that their
// own points' shadow rays are traced against: such a point is lit when
// sunVisible() says so and a shadow ray against the other draws meets
// nothing. Points on any other draw trace their shadow ray against
// everything, so a horizon changes only how its own surface shadows
// itself. A horizon is made for one sun direction (directionToSun); the
// renderer uses it only for a frame with that sun, and only when it is the
// frame's one horizon (with two, say two terrains, every point traces rays,
// so that each surface shadows the other). sunVisible() is called from
// worker threads: const and thread-safe.
#pragma once

#include "nimbus/engine/math.h"

namespace nimbus {

class SunHorizon {
 public:
  virtual ~SunHorizon() = default;
  // Whether the sun (its centre, as a shadow ray) is above the surface's own
  // horizon at world point p, a point of the surface.
  virtual bool sunVisible(const vec3& p) const = 0;
  virtual vec3 directionToSun() const = 0;
};

}  // namespace nimbus
