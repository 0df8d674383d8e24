// Combines the segments of all media along one ray with the opaque surface
// behind them, following the semantics documented in medium.h.
#pragma once

#include <span>
#include <vector>

#include "nimbus/engine/medium.h"

namespace nimbus {

struct CompositeResult {
  vec3 radiance{0.0f};         // what reaches the camera
  float transmittance = 1.0f;  // of all media between the near plane and the surface
};

// One medium's segments for a ray (sorted, non-overlapping).
using SegmentSpan = std::span<const MediumSegment>;

class Compositor {
 public:
  // Composites the media in front of tSurface over surfaceRadiance.
  // Segments (or parts of segments) beyond tSurface are ignored. Uses double
  // precision internally. Scratch buffers are kept between calls: use one
  // Compositor per thread.
  CompositeResult composite(std::span<const SegmentSpan> media, float tSurface, const vec3& surfaceRadiance);

 private:
  struct Event {
    double t;
    int medium;
    int segment;
    bool start;
  };
  std::vector<Event> events_;
  std::vector<int> active_;  // per medium: index of the active segment, or -1
};

}  // namespace nimbus
