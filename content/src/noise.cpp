#include "nimbus/content/noise.h"

#include <algorithm>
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

namespace {
float gradient3(int ix, int iy, int iz, uint32_t seed, float dx, float dy, float dz) {
  const uint32_t h = hash(uint32_t(ix) * 0x8da6b343u ^ hash(uint32_t(iy) * 0xd8163841u ^ hash(uint32_t(iz) * 0xcb1ab31fu ^ seed)));
  // Perlin's 12 edge directions (and 4 repeats).
  switch (h & 15u) {
    case 0: return dx + dy;
    case 1: return -dx + dy;
    case 2: return dx - dy;
    case 3: return -dx - dy;
    case 4: return dx + dz;
    case 5: return -dx + dz;
    case 6: return dx - dz;
    case 7: return -dx - dz;
    case 8: return dy + dz;
    case 9: return -dy + dz;
    case 10: return dy - dz;
    case 11: return -dy - dz;
    case 12: return dx + dy;
    case 13: return -dy + dz;
    case 14: return -dx + dy;
    default: return -dy - dz;
  }
}
}  // namespace

float gradientNoise3(float x, float y, float z, uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const int ix = int(fx), iy = int(fy), iz = int(fz);
  const float dx = x - fx, dy = y - fy, dz = z - fz;
  const float u = fade(dx), v = fade(dy), w = fade(dz);
  float c[8];
  for (int i = 0; i < 8; ++i) {
    const int ox = i & 1, oy = (i >> 1) & 1, oz = (i >> 2) & 1;
    c[i] = gradient3(ix + ox, iy + oy, iz + oz, seed, dx - float(ox), dy - float(oy), dz - float(oz));
  }
  const float x00 = c[0] + u * (c[1] - c[0]), x10 = c[2] + u * (c[3] - c[2]);
  const float x01 = c[4] + u * (c[5] - c[4]), x11 = c[6] + u * (c[7] - c[6]);
  const float y0 = x00 + v * (x10 - x00), y1 = x01 + v * (x11 - x01);
  return y0 + w * (y1 - y0);
}

float fbm3(float x, float y, float z, uint32_t seed, int octaves, float lacunarity, float gain) {
  float sum = 0.0f, amplitude = 1.0f, norm = 0.0f, frequency = 1.0f;
  for (int o = 0; o < octaves; ++o) {
    sum += amplitude * gradientNoise3(x * frequency, y * frequency, z * frequency, seed + uint32_t(o) * 7919u);
    norm += amplitude;
    amplitude *= gain;
    frequency *= lacunarity;
  }
  return norm > 0.0f ? sum / norm : 0.0f;
}

float worley3(float x, float y, float z, uint32_t seed) {
  const int ix = int(std::floor(x)), iy = int(std::floor(y)), iz = int(std::floor(z));
  float best = 4.0f;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int cx = ix + dx, cy = iy + dy, cz = iz + dz;
        const uint32_t h = hash(uint32_t(cx) * 0x8da6b343u ^ hash(uint32_t(cy) * 0xd8163841u ^ hash(uint32_t(cz) * 0xcb1ab31fu ^ seed)));
        const float px = float(cx) + float(h & 1023u) / 1023.0f;
        const float py = float(cy) + float((h >> 10) & 1023u) / 1023.0f;
        const float pz = float(cz) + float((h >> 20) & 1023u) / 1023.0f;
        const float d2 = (px - x) * (px - x) + (py - y) * (py - y) + (pz - z) * (pz - z);
        best = std::min(best, d2);
      }
  return std::sqrt(best);
}

}  // namespace nimbus
