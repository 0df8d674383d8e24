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

}  // namespace nimbus
