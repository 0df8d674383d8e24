#include "nimbus/content/noise.h"

#include <cmath>

namespace nimbus {

namespace {
uint32_t hash(uint32_t x) {  // lowbias32 (Wellons)
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}

float gradient(int ix, int iy, uint32_t seed, float dx, float dy) {
  const uint32_t h = hash(uint32_t(ix) * 0x8da6b343u ^ hash(uint32_t(iy) * 0xd8163841u ^ seed));
  // Eight unit-ish gradient directions.
  switch (h & 7u) {
    case 0: return dx + dy;
    case 1: return dx - dy;
    case 2: return -dx + dy;
    case 3: return -dx - dy;
    case 4: return dx;
    case 5: return -dx;
    case 6: return dy;
    default: return -dy;
  }
}

float fade(float t) { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); }
}  // namespace

float gradientNoise2(float x, float y, uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int ix = int(fx), iy = int(fy);
  const float dx = x - fx, dy = y - fy;
  const float u = fade(dx), v = fade(dy);
  const float n00 = gradient(ix, iy, seed, dx, dy);
  const float n10 = gradient(ix + 1, iy, seed, dx - 1.0f, dy);
  const float n01 = gradient(ix, iy + 1, seed, dx, dy - 1.0f);
  const float n11 = gradient(ix + 1, iy + 1, seed, dx - 1.0f, dy - 1.0f);
  const float a = n00 + u * (n10 - n00);
  const float b = n01 + u * (n11 - n01);
  return a + v * (b - a);
}

float fbm2(float x, float y, uint32_t seed, int octaves, float lacunarity, float gain) {
  float sum = 0.0f, amplitude = 1.0f, norm = 0.0f, frequency = 1.0f;
  for (int o = 0; o < octaves; ++o) {
    sum += amplitude * gradientNoise2(x * frequency, y * frequency, seed + uint32_t(o) * 1013u);
    norm += amplitude;
    amplitude *= gain;
    frequency *= lacunarity;
  }
  return norm > 0.0f ? sum / norm : 0.0f;
}

}  // namespace nimbus
