#include "nimbus/content/phantoms.h"

#include <cmath>
#include <algorithm>
#include <functional>
#include <optional>

#include "nimbus/engine/log.h"
#include "nimbus/engine/parallel.h"
#include "nimbus/volumes/series_store.h"

namespace nimbus {

namespace {

std::shared_ptr<VolumeGrid> fill(int n, float sizeMetres, const std::string& name,
                                 const std::function<double(double, double, double)>& f) {
  const float spacing = sizeMetres / float(n - 1);
  auto g = VolumeGrid::create(glm::ivec3(n), vec3(spacing), VoxelType::Float32, "phantom:" + name).value();
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const double px = -1.0 + 2.0 * x / (n - 1), py = -1.0 + 2.0 * y / (n - 1), pz = -1.0 + 2.0 * z / (n - 1);
        g->at(x, y, z) = float(f(px, py, pz));
      }
  g->finalize();
  return g;
}

}  // namespace

std::shared_ptr<VolumeGrid> makeSpherePhantom(int n, float radius, float sizeMetres) {
  return fill(n, sizeMetres, "sphere", [&](double x, double y, double z) {
    return 1.0 - std::sqrt(x * x + y * y + z * z) / radius;
  });
}

std::shared_ptr<VolumeGrid> makeTorusPhantom(int n, float ring, float tube, float sizeMetres) {
  return fill(n, sizeMetres, "torus", [&](double x, double y, double z) {
    const double q = std::sqrt(x * x + y * y) - ring;
    return (tube - std::sqrt(q * q + z * z)) / tube;
  });
}

double marschnerLobb(double x, double y, double z) {
  constexpr double fm = 6.0, alpha = 0.25;
  const double r = std::sqrt(x * x + y * y);
  const double rho = std::cos(2.0 * M_PI * fm * std::cos(M_PI * r / 2.0));
  return (1.0 - std::sin(M_PI * z / 2.0) + alpha * (1.0 + rho)) / (2.0 * (1.0 + alpha));
}

std::shared_ptr<VolumeGrid> makeMarschnerLobb(int n, float sizeMetres) { return fill(n, sizeMetres, "marschner-lobb", marschnerLobb); }

std::shared_ptr<VolumeGrid> makeSheppLogan(int n, float sizeMetres) {
  // Kak & Slaney's 3D head: centre, semi-axes, rotation about z (degrees), density.
  struct Ellipsoid {
    double x, y, z, a, b, c, phi, rho;
  };
  static const Ellipsoid e[] = {
      {0, 0, 0, 0.69, 0.92, 0.9, 0, 2.0},          {0, -0.0184, 0, 0.6624, 0.874, 0.88, 0, -0.98},
      {-0.22, 0, -0.25, 0.41, 0.16, 0.21, 108, -0.02}, {0.22, 0, -0.25, 0.31, 0.11, 0.22, 72, -0.02},
      {0, 0.35, -0.25, 0.21, 0.25, 0.5, 0, 0.02},  {0, 0.1, -0.25, 0.046, 0.046, 0.046, 0, 0.02},
      {-0.08, -0.605, -0.25, 0.046, 0.023, 0.02, 0, 0.01}, {0, -0.1, -0.25, 0.046, 0.046, 0.046, 0, 0.02},
      {0, -0.605, -0.25, 0.023, 0.023, 0.02, 0, 0.01}, {0.06, -0.605, -0.25, 0.046, 0.023, 0.02, 90, 0.01}};
  return fill(n, sizeMetres, "shepp-logan", [&](double x, double y, double z) {
    double v = 0.0;
    for (const Ellipsoid& q : e) {
      const double c = std::cos(q.phi * M_PI / 180.0), s = std::sin(q.phi * M_PI / 180.0);
      const double dx = x - q.x, dy = y - q.y, dz = z - q.z;
      const double u = c * dx + s * dy, w = -s * dx + c * dy;
      if (u * u / (q.a * q.a) + w * w / (q.b * q.b) + dz * dz / (q.c * q.c) <= 1.0) v += q.rho;
    }
    return std::clamp(v / 2.0, 0.0, 1.0);
  });
}

std::shared_ptr<VolumeGrid> makeLinearField(int n, const vec3& gradient, float sizeMetres) {
  return fill(n, sizeMetres, "linear", [&](double x, double y, double z) {
    return gradient.x * x + gradient.y * y + gradient.z * z;
  });
}

std::shared_ptr<VolumeGrid> makeTemporalBonePhantom(glm::ivec3 dims, float spacingMetres) {
  auto g = VolumeGrid::create(dims, vec3(spacingMetres), VoxelType::UInt8, "phantom:temporal-bone").value();
  // Positions in [-1, 1]^3 of the grid's box.
  const vec3 half = 0.5f * vec3(dims - 1);
  auto unit = [&](int x, int y, int z) { return (vec3(x, y, z) - half) / half; };
  // Air cells: spheres inside the bone, from a fixed linear congruential sequence.
  struct Cell {
    vec3 centre;
    float radius;
  };
  std::vector<Cell> cells;
  uint32_t state = 20041;
  auto next = [&] {
    state = state * 1664525u + 1013904223u;
    return float(state >> 8) / float(1u << 24);
  };
  for (int i = 0; i < 400; ++i) {
    const vec3 c(-0.55f + 1.1f * next(), -0.5f + 1.0f * next(), -0.55f + 1.1f * next());
    cells.push_back(Cell{c, 0.02f + 0.05f * next()});
  }
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x) {
        const vec3 p = unit(x, y, z);
        float v = 0.0f;
        if (glm::dot(p / vec3(0.95f, 0.9f, 0.95f), p / vec3(0.95f, 0.9f, 0.95f)) < 1.0f) v = 60.0f;  // soft tissue
        const vec3 b = p / vec3(0.7f, 0.65f, 0.75f);
        if (glm::dot(b, b) < 1.0f) {
          v = 220.0f + 20.0f * std::sin(9.0f * p.x) * std::cos(7.0f * p.y);  // bone, with some texture
          for (const Cell& c : cells) {
            const vec3 d = (p - c.centre) * vec3(1.0f, 1.0f, 0.5f);  // z is half the voxels: cells stay round in metres
            if (glm::dot(d, d) < c.radius * c.radius) {
              v = 10.0f;  // air
              break;
            }
          }
          const float canal = glm::length(vec2(p.y + 0.1f, p.z - 0.15f));
          if (canal < 0.08f) v = 30.0f;
        }
        g->at(x, y, z) = std::round(v);
      }
  g->finalize();
  return g;
}

std::vector<std::string> phantomNames() { return {"sphere", "torus", "marschner-lobb", "shepp-logan", "temporal-bone"}; }

Result<std::shared_ptr<VolumeGrid>> makePhantom(const std::string& name, int n) {
  if (n < 4 || n > 1024) return Error("", "", "phantom size must be in [4, 1024], got " + std::to_string(n));
  if (name == "sphere") return makeSpherePhantom(n);
  if (name == "torus") return makeTorusPhantom(n);
  if (name == "marschner-lobb") return makeMarschnerLobb(n);
  if (name == "shepp-logan") return makeSheppLogan(n);
  if (name == "temporal-bone") return makeTemporalBonePhantom(glm::ivec3(n, n, std::max(2, n / 2)));
  std::string list;
  for (const std::string& p : phantomNames()) list += (list.empty() ? "" : ", ") + p;
  return Error("", "", "unknown phantom '" + name + "' (known: " + list + ")");
}

// ------------------------------------------------------------------ series (paper 003)

namespace {

using SeriesValue = std::function<double(double, double, double, int)>;

// Frames f = 0 .. frames - 1 of value(x, y, z, f) on an n^3 grid over
// [-1, 1]^3, 8-bit (rounded), 0 empty; fed to the encoder frame by frame.
Status feedSeries(int n, int frames, float sizeMetres, const std::string& name, const SeriesValue& value,
                  SeriesEncoder& encoder, bool outOfCore) {
  if (n < 2 || n > 1024) return Error("phantom:" + name, "", "size " + std::to_string(n) + " must be in [2, 1024]");
  if (frames < 1 || frames > 100000) return Error("phantom:" + name, "", "frames " + std::to_string(frames) + " must be in [1, 100000]");
  // Every frame is made and compared: bound the work (the encoding's own
  // size is checked against the memory limit as it grows). Out of core,
  // only the time is bounded (2^35 voxel-frames: minutes).
  const uint64_t work = uint64_t(n) * uint64_t(n) * uint64_t(n) * uint64_t(frames);
  if (work > (uint64_t(1) << (outOfCore ? 35 : 33)))
    return Error("phantom:" + name, "", "size " + std::to_string(n) + "^3 x " + std::to_string(frames) + " frames is more than 2^" +
                                            (outOfCore ? "35 voxel-frames to make" : "33 voxel-frames to make in memory (give the series 'outOfCore')"));
  auto grid = VolumeGrid::create(glm::ivec3(n), vec3(sizeMetres / float(n - 1)), VoxelType::UInt8, "phantom:" + name);
  if (!grid) return grid.error();
  VolumeGrid& g = **grid;
  TrleParams params;
  params.emptyUpTo = 0.0f;
  params.emptyValue = 0.0f;
  for (int f = 0; f < frames; ++f) {
    parallelFor(0, n, 1, [&](IndexRange r) {
      for (int z = r.lo; z < r.hi; ++z)
        for (int y = 0; y < n; ++y)
          for (int x = 0; x < n; ++x) {
            const double px = -1.0 + 2.0 * x / (n - 1), py = -1.0 + 2.0 * y / (n - 1), pz = -1.0 + 2.0 * z / (n - 1);
            g.at(x, y, z) = float(std::clamp(std::round(value(px, py, pz, f)), 0.0, 255.0));
          }
    });
    if (Status s = encoder.add(g, params, "phantom:" + name); !s) return s;
    if (outOfCore && (f + 1 == frames || (f + 1) % 10 == 0))
      logInfo("phantom:" + name + ": frame " + std::to_string(f + 1) + " of " + std::to_string(frames) + " encoded");
  }
  return Ok{};
}

// The phantoms' values (see phantoms.h).
std::optional<SeriesValue> seriesValue(const std::string& name, int frames) {
  if (name == "fireball")
    return SeriesValue([frames](double x, double y, double z, int f) {
      constexpr double radius = 0.8;
      const double r = std::sqrt(x * x + y * y + z * z);
      if (r > radius) return 0.0;
      const int frozen = int(std::ceil(double(frames) * (1.0 - r / radius)));  // the frame this shell stops changing
      const int t = std::min(f, frozen);
      return 60.0 + 190.0 * (0.5 + 0.5 * std::sin(12.0 * r / radius + 1.7 * double(t)));
    });
  if (name == "movingball")
    return SeriesValue([frames](double x, double y, double z, int f) {
      const double cx = frames > 1 ? -0.5 + double(f) / double(frames - 1) : 0.0;
      return (x - cx) * (x - cx) + y * y + z * z <= 0.25 * 0.25 ? 200.0 : 0.0;
    });
  if (name == "lesion")
    return SeriesValue([frames](double x, double y, double z, int f) {
      const double grow = frames > 1 ? double(f) / double(frames - 1) : 1.0;
      const double radius = 0.3 + 0.5 * grow;
      // Lobes: the radius varies with direction, so the shape is not a sphere.
      const double r = std::sqrt(x * x + y * y + z * z);
      const double lobes = r > 0.0 ? 1.0 + 0.18 * (x * y + y * z - 0.6 * z * x) / (r * r) : 1.0;
      const double d = r / (radius * lobes);
      if (d > 1.0) return 0.0;
      if (d > 0.8) return 220.0;  // the enhancing rim
      return 40.0 + 120.0 * (1.0 - std::exp(-double(f) / 6.0));
    });
  return std::nullopt;
}

Result<std::shared_ptr<const TrleSeries>> inMemory(const std::string& name, int n, int frames, float sizeMetres) {
  const std::optional<SeriesValue> value = seriesValue(name, frames);
  if (!value) return Error("phantom:" + name, "", "unknown series phantom (fireball, movingball, lesion)");
  SeriesEncoder encoder;
  if (Status s = feedSeries(n, frames, sizeMetres, name, *value, encoder, false); !s) return s.error();
  Result<std::shared_ptr<const VolumeSeries>> series = encoder.finish();
  if (!series) return series.error();
  return std::static_pointer_cast<const TrleSeries>(*series);
}

}  // namespace

Result<std::shared_ptr<const TrleSeries>> makeFireballSeries(int n, int frames, float sizeMetres) {
  return inMemory("fireball", n, frames, sizeMetres);
}

Result<std::shared_ptr<const TrleSeries>> makeMovingballSeries(int n, int frames, float sizeMetres) {
  return inMemory("movingball", n, frames, sizeMetres);
}

Result<std::shared_ptr<const TrleSeries>> makeLesionSeries(int n, int frames, float sizeMetres) {
  return inMemory("lesion", n, frames, sizeMetres);
}

std::vector<std::string> seriesPhantomNames() { return {"fireball", "movingball", "lesion"}; }

Result<std::shared_ptr<const TrleSeries>> makeSeriesPhantom(const std::string& name, int n, int frames) {
  return inMemory(name, n, frames, name == "lesion" ? 0.06f : 0.2f);
}

Status encodeSeriesPhantom(const std::string& name, int n, int frames, SeriesEncoder& encoder) {
  const std::optional<SeriesValue> value = seriesValue(name, frames);
  if (!value) return Error("phantom:" + name, "", "unknown series phantom (fireball, movingball, lesion)");
  return feedSeries(n, frames, name == "lesion" ? 0.06f : 0.2f, name, *value, encoder, true);
}

}  // namespace nimbus
