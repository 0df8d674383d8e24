#include "nimbus/engine/frame.h"

namespace nimbus {

SkyModel::SkyModel(const vec3& zenith, const vec3& horizon, const vec3& ground, float intensity, float sunGlow,
                   const SunLight& sun)
    : zenith_(zenith * intensity), horizon_(horizon * intensity), ground_(ground * intensity), sunGlow_(sunGlow),
      sun_(sun) {
  if (sun_.present) {
    // A uniform disk whose radiance integrates to the sun's irradiance.
    const float r = std::max(sun_.angularRadius, 1.0e-4f);
    const float solidAngle = 2.0f * kPi * (1.0f - std::cos(r));
    sunDiskRadiance_ = sun_.irradiance / solidAngle;
  }
  // Irradiance on up- and down-facing surfaces, by midpoint quadrature over
  // the hemisphere in (cos theta, phi). Done once per frame; 64 x 32 samples.
  constexpr int kTheta = 64, kPhi = 32;
  for (int hemi = 0; hemi < 2; ++hemi) {
    const float sign = hemi == 0 ? 1.0f : -1.0f;
    vec3 sum(0.0f);
    for (int i = 0; i < kTheta; ++i) {
      const float mu = (float(i) + 0.5f) / float(kTheta);  // cos theta
      const float sinT = std::sqrt(std::max(0.0f, 1.0f - mu * mu));
      for (int j = 0; j < kPhi; ++j) {
        const float phi = 2.0f * kPi * (float(j) + 0.5f) / float(kPhi);
        const vec3 dir(sinT * std::cos(phi), sign * mu, sinT * std::sin(phi));
        sum += background(dir) * mu;
      }
    }
    // E = int L cos dw = int_0^1 int_0^2pi L mu dphi dmu.
    const vec3 e = sum * (2.0f * kPi / float(kTheta * kPhi));
    (hemi == 0 ? upperIrradiance_ : lowerIrradiance_) = e;
  }
}

vec3 SkyModel::background(const vec3& dir) const {
  vec3 base;
  if (dir.y >= 0.0f) {
    const float w = std::pow(dir.y, 0.45f);
    base = glm::mix(horizon_, zenith_, w);
  } else {
    // Soft transition below the horizon so the horizon line is not razor sharp.
    const float w = std::min(1.0f, -dir.y * 8.0f);
    base = glm::mix(horizon_, ground_, w);
  }
  if (sun_.present && sunGlow_ > 0.0f) {
    const float c = std::max(0.0f, glm::dot(dir, sun_.directionToSun));
    const float glow = sunGlow_ * (0.25f * std::pow(c, 8.0f) + 0.75f * std::pow(c, 64.0f));
    base += glow * sun_.irradiance * (1.0f / kPi) * (dir.y >= 0.0f ? 1.0f : 0.2f);
  }
  return base;
}

vec3 SkyModel::radiance(const vec3& dir) const {
  vec3 l = background(dir);
  if (sun_.present && glm::dot(dir, sun_.directionToSun) >= std::cos(sun_.angularRadius)) l += sunDiskRadiance_;
  return l;
}

vec3 SkyModel::irradiance(const vec3& n) const {
  // Blend of the two hemispheres by the normal's elevation: exact for up and
  // down, a smooth approximation in between.
  const float w = 0.5f + 0.5f * std::clamp(n.y, -1.0f, 1.0f);
  return glm::mix(lowerIrradiance_, upperIrradiance_, w);
}

}  // namespace nimbus
