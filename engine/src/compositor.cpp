#include "nimbus/engine/compositor.h"

#include <algorithm>

namespace nimbus {

namespace {

struct Accumulator {
  dvec3 radiance{0.0};
  double transmittance = 1.0;

  void add(const MediumSegment& s) {
    radiance += transmittance * dvec3(s.radiance);
    transmittance *= std::exp(-double(s.opticalDepth));
  }
  // A homogeneous stretch of length dt with extinction sigma and emission q.
  void addHomogeneous(double dt, double sigma, const dvec3& q) {
    const double tau = sigma * dt;
    radiance += transmittance * q * (dt * oneMinusExpOverX(tau));
    transmittance *= std::exp(-tau);
  }
};

// Extinction and emission densities of a segment treated as homogeneous.
void densities(const MediumSegment& s, double& sigma, dvec3& q) {
  const double length = double(s.tFar) - double(s.tNear);
  const double tau = s.opticalDepth;
  sigma = tau / length;
  q = dvec3(s.radiance) / (length * oneMinusExpOverX(tau));
}

}  // namespace

CompositeResult Compositor::composite(std::span<const SegmentSpan> media, float tSurface,
                                      const vec3& surfaceRadiance) {
  int mediaInFront = 0, only = -1;
  for (size_t m = 0; m < media.size(); ++m) {
    if (!media[m].empty() && media[m].front().tNear < tSurface) {
      ++mediaInFront;
      only = int(m);
    }
  }
  Accumulator acc;

  auto addClipped = [&](const MediumSegment& s) {
    if (s.tFar <= tSurface) {
      acc.add(s);
    } else {
      double sigma;
      dvec3 q;
      densities(s, sigma, q);
      acc.addHomogeneous(double(tSurface) - double(s.tNear), sigma, q);
    }
  };

  if (mediaInFront == 1) {
    // The common case: one medium along this ray, composited exactly as given.
    for (const MediumSegment& s : media[size_t(only)]) {
      if (s.tNear >= tSurface) break;
      addClipped(s);
    }
  } else if (mediaInFront > 1) {
    events_.clear();
    for (size_t m = 0; m < media.size(); ++m) {
      for (size_t j = 0; j < media[m].size(); ++j) {
        const MediumSegment& s = media[m][j];
        if (s.tNear >= tSurface) break;
        events_.push_back(Event{s.tNear, int(m), int(j), true});
        if (s.tFar > s.tNear) events_.push_back(Event{std::min(double(s.tFar), double(tSurface)), int(m), int(j), false});
      }
    }
    // Total order: by t, ends before starts, then by medium and segment, so
    // the result never depends on the sort implementation.
    std::sort(events_.begin(), events_.end(), [](const Event& a, const Event& b) {
      if (a.t != b.t) return a.t < b.t;
      if (a.start != b.start) return !a.start;
      if (a.medium != b.medium) return a.medium < b.medium;
      return a.segment < b.segment;
    });
    active_.assign(media.size(), -1);
    int activeCount = 0;
    double prevT = events_.empty() ? 0.0 : events_.front().t;
    for (const Event& e : events_) {
      if (e.t > prevT && activeCount > 0) {
        // Integrate [prevT, e.t] over the active segments.
        int single = -1;
        double sigma = 0.0;
        dvec3 q(0.0);
        for (size_t m = 0; m < media.size(); ++m) {
          if (active_[m] < 0) continue;
          const MediumSegment& s = media[m][size_t(active_[m])];
          single = activeCount == 1 ? int(m) : -1;
          double sm;
          dvec3 qm;
          densities(s, sm, qm);
          sigma += sm;
          q += qm;
        }
        const MediumSegment* whole = single >= 0 ? &media[size_t(single)][size_t(active_[size_t(single)])] : nullptr;
        if (whole && prevT == double(whole->tNear) && e.t == std::min(double(whole->tFar), double(tSurface))) {
          addClipped(*whole);  // not overlapped anywhere: exact
        } else {
          acc.addHomogeneous(e.t - prevT, sigma, q);
        }
      }
      prevT = e.t;
      const MediumSegment& s = media[size_t(e.medium)][size_t(e.segment)];
      if (e.start) {
        if (s.tFar > s.tNear) {
          active_[size_t(e.medium)] = e.segment;
          ++activeCount;
        } else {
          acc.add(s);  // zero-length layer
        }
      } else {
        active_[size_t(e.medium)] = -1;
        --activeCount;
      }
    }
  }

  CompositeResult r;
  r.radiance = vec3(acc.radiance + acc.transmittance * dvec3(surfaceRadiance));
  r.transmittance = float(acc.transmittance);
  return r;
}

}  // namespace nimbus
