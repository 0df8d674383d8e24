// Seeded, deterministic gradient noise (Perlin's improved noise on an
// integer-hash lattice). The same seed and coordinates give the same value
// on every machine and thread.
#pragma once

#include <cstdint>

namespace nimbus {

// Gradient noise in about [-1, 1], zero at integer lattice points.
float gradientNoise2(float x, float y, uint32_t seed);

// Fractional Brownian motion: sum of `octaves` noise layers, each at
// `lacunarity` times the frequency and `gain` times the amplitude of the
// previous; normalised by the amplitude sum to about [-1, 1].
float fbm2(float x, float y, uint32_t seed, int octaves, float lacunarity = 2.0f, float gain = 0.5f);

// 3D gradient noise in about [-1, 1] and its fBm, as the 2D ones.
float gradientNoise3(float x, float y, float z, uint32_t seed);
float fbm3(float x, float y, float z, uint32_t seed, int octaves, float lacunarity = 2.0f, float gain = 0.5f);

// Worley (cellular) noise: distance to the nearest of one jittered feature
// point per unit cell, in [0, about 1.5].
float worley3(float x, float y, float z, uint32_t seed);

}  // namespace nimbus
