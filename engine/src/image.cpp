#include "nimbus/engine/image.h"

#include "nimbus/engine/atomic_file.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace nimbus {

namespace OIIO = OIIO_NAMESPACE;

void FrameImage::resize(int w, int h) {
  width = w;
  height = h;
  color.assign(size_t(w) * size_t(h), vec3(0.0f));
  depth.assign(size_t(w) * size_t(h), kInfinity);
}

namespace {
float acesFilmic(float x) {
  // Narkowicz 2015, "ACES Filmic Tone Mapping Curve". The curve reaches 1
  // at x = 7.24 and stays above it: cut x at 16 first, so that the
  // products cannot overflow (inf / inf is NaN above about 1e19).
  constexpr float a = 2.51f, b = 0.03f, c = 2.43f, d = 0.59f, e = 0.14f;
  x = std::min(x, 16.0f);
  return std::clamp((x * (a * x + b)) / (x * (c * x + d) + e), 0.0f, 1.0f);
}

// Linear value after exposure, defined for every input: NaN and negative
// values are black, +inf is white.
float exposed(float linear, float exposure) {
  const float x = linear * exposure;
  if (std::isnan(x) || x <= 0.0f) return 0.0f;
  return std::min(x, 16.0f);
}
float srgbEncode(float y) { return y <= 0.0031308f ? 12.92f * y : 1.055f * std::pow(y, 1.0f / 2.4f) - 0.055f; }

// 8-bit sRGB code for a display value in [0, 1], by table: the pow of the
// sRGB curve per channel would dominate writing a frame. 2^16 entries keep
// every code exact to within one step of rounding.
const std::vector<uint8_t>& srgbTable() {
  static const std::vector<uint8_t> table = [] {
    std::vector<uint8_t> t(65536);
    for (size_t i = 0; i < t.size(); ++i)
      t[i] = uint8_t(std::lround(255.0f * srgbEncode(float(i) / float(t.size() - 1))));
    return t;
  }();
  return table;
}
}  // namespace

float toneMapChannel(float linear, float exposure) { return srgbEncode(acesFilmic(exposed(linear, exposure))); }


std::vector<uint8_t> toneMap(const FrameImage& image, const ToneMapSettings& settings) {
  std::vector<uint8_t> out(size_t(image.width) * size_t(image.height) * 3);
  const std::vector<uint8_t>& table = srgbTable();
  const float scale = float(table.size() - 1);
  for (size_t i = 0; i < image.color.size(); ++i) {
    for (int c = 0; c < 3; ++c)
      out[i * 3 + size_t(c)] = table[size_t(acesFilmic(exposed(image.color[i][c], settings.exposure)) * scale + 0.5f)];
  }
  return out;
}

namespace {
Status oiioError(const std::filesystem::path& file, const std::string& what, const std::string& detail) {
  return Error(file.string(), "", what + (detail.empty() ? "" : ": " + detail));
}

// The image encoded in memory, in the format of the file's extension, then
// written whole with every write checked (OIIO's PNG writer does not report
// a failed write: a full disk would leave a truncated PNG behind).
Status encodeAndWrite(const std::filesystem::path& file, const OIIO::ImageSpec& spec, OIIO::TypeDesc type,
                      const void* pixels) {
  auto out = OIIO::ImageOutput::create(file.string());
  if (!out) return oiioError(file, "cannot write this image format", OIIO::geterror());
  std::vector<unsigned char> bytes;
  OIIO::Filesystem::IOVecOutput memory(bytes);
  if (!out->supports("ioproxy") || !out->set_ioproxy(&memory))
    return oiioError(file, "cannot encode this image format in memory", out->geterror());
  if (!out->open(file.string(), spec)) return oiioError(file, "cannot encode", out->geterror());
  if (!out->write_image(type, pixels)) {
    const std::string msg = out->geterror();
    out->close();
    return oiioError(file, "cannot encode", msg);
  }
  if (!out->close()) return oiioError(file, "cannot encode", out->geterror());
  return writeBytesAtomically(file, bytes.data(), bytes.size());
}

}  // namespace

Status writeRgb8(const std::filesystem::path& file, const Rgb8Image& image) {
  OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
  spec.attribute("png:compressionLevel", 3);  // a quarter of the default's time, files about 10 % larger
  return encodeAndWrite(file, spec, OIIO::TypeDesc::UINT8, image.pixels.data());
}


Status writePng(const std::filesystem::path& file, const FrameImage& image, const ToneMapSettings& settings) {
  Rgb8Image rgb{image.width, image.height, toneMap(image, settings)};
  return writeRgb8(file, rgb);
}

Status writeExr(const std::filesystem::path& file, const FrameImage& image) {
  OIIO::ImageSpec spec(image.width, image.height, 4, OIIO::TypeDesc::FLOAT);
  spec.channelnames = {"R", "G", "B", "Z"};
  spec.z_channel = 3;
  spec.attribute("compression", "zip");
  std::vector<float> pixels(size_t(image.width) * size_t(image.height) * 4);
  // Colour is finite whatever the frame holds (NaN as 0, infinities as the
  // largest float); Z is +inf where no surface was hit.
  auto finite = [](float v) {
    if (std::isnan(v)) return 0.0f;
    return std::clamp(v, -std::numeric_limits<float>::max(), std::numeric_limits<float>::max());
  };
  for (size_t i = 0; i < image.color.size(); ++i) {
    pixels[i * 4 + 0] = finite(image.color[i].r);
    pixels[i * 4 + 1] = finite(image.color[i].g);
    pixels[i * 4 + 2] = finite(image.color[i].b);
    pixels[i * 4 + 3] = image.depth[i];
  }
  return encodeAndWrite(file, spec, OIIO::TypeDesc::FLOAT, pixels.data());
}

Status writeImage(const std::filesystem::path& file, const FrameImage& image, const ToneMapSettings& settings) {
  const std::string ext = file.extension().string();
  if (ext == ".png" || ext == ".PNG") return writePng(file, image, settings);
  if (ext == ".exr" || ext == ".EXR") return writeExr(file, image);
  return Error(file.string(), "", "unsupported image extension '" + ext + "' (use .png or .exr)");
}

Result<Rgb8Image> readRgb8(const std::filesystem::path& file) {
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) return Error(file.string(), "", "cannot read image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  Rgb8Image img{spec.width, spec.height, {}};
  img.pixels.resize(size_t(spec.width) * size_t(spec.height) * 3);
  // Read the first three channels as 8-bit (OIIO converts).
  if (!in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, img.pixels.data()))
    return Error(file.string(), "", "cannot decode image: " + in->geterror());
  in->close();
  return img;
}

Result<FrameImage> readExr(const std::filesystem::path& file) {
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) return Error(file.string(), "", "cannot read image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.nchannels < 3) return Error(file.string(), "", "expected at least 3 channels");
  std::vector<float> px(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data()))
    return Error(file.string(), "", "cannot decode image: " + in->geterror());
  FrameImage img;
  img.resize(spec.width, spec.height);
  const int z = spec.channelindex("Z");
  for (size_t i = 0; i < img.color.size(); ++i) {
    const float* p = &px[i * size_t(spec.nchannels)];
    img.color[i] = vec3(p[0], p[1], p[2]);
    if (z >= 0) img.depth[i] = p[z];
  }
  return img;
}

uint64_t imageDigest(const FrameImage& image) {
  uint64_t h = 1469598103934665603ull;
  auto mix = [&](const void* data, size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) {
      h ^= p[i];
      h *= 1099511628211ull;
    }
  };
  mix(&image.width, sizeof image.width);
  mix(&image.height, sizeof image.height);
  mix(image.color.data(), image.color.size() * sizeof(vec3));
  mix(image.depth.data(), image.depth.size() * sizeof(float));
  return h;
}

std::string digestHex(uint64_t digest) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(digest));
  return buf;
}

}  // namespace nimbus
