// Frame images and their output: linear HDR colour plus depth per pixel.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/engine/result.h"

namespace nimbus {

struct FrameImage {
  int width = 0;
  int height = 0;
  std::vector<vec3> color;   // linear HDR radiance, row 0 at the top
  std::vector<float> depth;  // distance along the primary ray to the opaque surface, metres; +inf for sky

  void resize(int w, int h);
  vec3& at(int x, int y) { return color[size_t(y) * size_t(width) + size_t(x)]; }
  const vec3& at(int x, int y) const { return color[size_t(y) * size_t(width) + size_t(x)]; }
};

struct ToneMapSettings {
  float exposure = 1.0f;  // linear scale applied before the curve
};

// ACES filmic curve (Narkowicz's fit), then the sRGB transfer function, to
// 8-bit RGB (3 bytes per pixel, row 0 at the top).
std::vector<uint8_t> toneMap(const FrameImage& image, const ToneMapSettings& settings = {});
float toneMapChannel(float linear, float exposure);  // one channel to display [0,1]

// Tone-mapped 8-bit PNG.
Status writePng(const std::filesystem::path& file, const FrameImage& image, const ToneMapSettings& settings = {});
// Linear float EXR with channels R, G, B and Z (depth).
Status writeExr(const std::filesystem::path& file, const FrameImage& image);
// By extension: .png or .exr.
Status writeImage(const std::filesystem::path& file, const FrameImage& image, const ToneMapSettings& settings = {});

// An 8-bit RGB image (golden references, difference images).
struct Rgb8Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> pixels;  // 3 per pixel
};
Result<Rgb8Image> readRgb8(const std::filesystem::path& file);
Status writeRgb8(const std::filesystem::path& file, const Rgb8Image& image);
// Reads an EXR written by writeExr (R, G, B and, when present, Z).
Result<FrameImage> readExr(const std::filesystem::path& file);

// A 64-bit digest (FNV-1a) of the colour and depth bits: equal digests mean
// bit-identical frames.
uint64_t imageDigest(const FrameImage& image);
std::string digestHex(uint64_t digest);

}  // namespace nimbus
