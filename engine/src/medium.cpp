#include "nimbus/engine/medium.h"

namespace nimbus {

double oneMinusExpOverX(double x) {
  if (x < 1.0e-4) return 1.0 - x * (0.5 - x / 6.0);  // Taylor series, error < 1e-17
  return -std::expm1(-x) / x;
}

MediumSegment homogeneousSegment(float tNear, float tFar, float sigmaT, const vec3& emission) {
  MediumSegment s;
  s.tNear = tNear;
  s.tFar = std::max(tNear, tFar);
  const double length = double(s.tFar) - double(s.tNear);
  // Clamp so that tau stays finite for absurd inputs; exp(-1e30) is 0 anyway.
  const double tau = std::min(double(std::max(sigmaT, 0.0f)) * length, 1.0e30);
  s.opticalDepth = float(tau);
  s.radiance = vec3(dvec3(emission) * (length * oneMinusExpOverX(tau)));
  return s;
}

float Medium::opticalDepth(const Ray& ray, float tMin, float tMax) const {
  thread_local std::vector<MediumSegment> segs;
  segs.clear();
  segments(PixelRay{ray, -1, -1, true}, tMin, tMax, segs);
  double tau = 0.0;
  for (const MediumSegment& s : segs) tau += double(s.opticalDepth);
  return float(std::min(tau, 1.0e30));
}

}  // namespace nimbus
