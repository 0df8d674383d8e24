// The CPU frame renderer: surfaces through Embree, then media, per tile.
//
// For each tile (in parallel on a ThreadArena of `threads` workers, parallel.h):
//   1. primary rays against all opaque geometry (Embree; 16-wide packets
//      over 4x4 pixel blocks, or single rays), depth = distance along the ray;
//   2. sun shadows by occlusion rays, Lambert + sky-ambient shading with
//      glTF base colour (factor x texture x vertex colour);
//   3. every medium's segments along each pixel's ray between the near plane
//      and the surface depth, combined by the Compositor (medium.h).
// Determinism: each pixel's result depends only on the frame and the pixel,
// never on thread count, tile size or scheduling. In packet mode tiles are
// made of whole 4x4 blocks aligned to the image (the tile size is rounded up
// to a multiple of 4), so a pixel is always traced in the same packet.
#pragma once

#include <memory>

#include "nimbus/engine/frame.h"
#include "nimbus/engine/image.h"
#include "nimbus/engine/media_shadows.h"
#include "nimbus/engine/profiler.h"
#include "nimbus/engine/result.h"
#include "nimbus/engine/sun_visibility.h"

namespace nimbus {

enum class RayMode { Packet, Single };

struct RenderSettings {
  int threads = 0;      // worker threads; 0 = all hardware threads
  int tileSize = 32;    // pixels; rounded up to a multiple of 4 in packet mode
  RayMode rayMode = RayMode::Packet;
  bool shadows = true;  // sun shadows by occlusion rays
  // Sun shadows cast by media onto surfaces (media_shadows.h): off, a
  // sun-space map per medium (resolution^2 texels, slices along the sun), or
  // exact optical depth per shadow ray.
  MediaShadows mediaShadows = MediaShadows::Coarse;
  int shadowMapResolution = 128;
  int shadowMapSlices = 16;
  // Sunlight inside media (sun_visibility.h): surfaces and other media
  // shadowing the sun in fog and clouds (light shafts): off, a sun-space
  // depth map of the surfaces (resolution^2 texels over the lit media) with
  // the media's maps asked at the media's vertices (coarse) or along every
  // pixel's ray (fine), or exact rays.
  LightShafts lightShafts = LightShafts::Coarse;
  int lightShaftMapResolution = 256;
  // Anti-aliasing: primary rays per pixel at fixed offsets (subpixelSample),
  // averaged. 1 = the pixel centre. The whole frame (surfaces, media
  // preparation, compositing) is rendered once per sample.
  int samplesPerPixel = 1;
};

// Sample k of n within a pixel, in [0, 1)^2: a stratified grid (cell
// centres) when n is a square, else Roberts' R2 sequence; (0.5, 0.5) for n = 1.
vec2 subpixelSample(int k, int n);

// What the ray through a point of the image meets first (the editor's
// picking): the nearest surface, or a medium whose bounds the ray enters
// before that surface (the nearest such entry).
struct PickHit {
  bool hit = false;
  bool medium = false;    // a medium's bounds rather than a surface
  uint32_t entity = 0;    // the entity's index
  float t = 0.0f;         // metres along the ray to the surface or the bounds' entry
};

class Renderer {
 public:
  explicit Renderer(const RenderSettings& settings = {});
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  const RenderSettings& settings() const;
  int threadCount() const;

  // Renders `frame` at frame.camera.width x height into `image`. Calls
  // prepare() on the frame's media first. Surface acceleration structures are
  // built on first use of a mesh and cached while the mesh is in use.
  // Profiler entries: render/surfaces/commit, render/media/prepare (wall),
  // render/surfaces/trace, render/surfaces/shade, render/media/<kind>,
  // render/composite (thread time), render (wall), render/media/shadowMaps
  // (wall) and render/surfaces/mediaShadows (thread time) when media cast
  // shadows; counters rays/primary, rays/shadow, rays/mediaShadow (shadow
  // rays whose media transmittance was computed), media/overlapRays,
  // camera/insideSolid; render/media/sunLight (wall: the surfaces' sun-space
  // depth map) and shadows/surfaceMapBytes when a lit medium can be shadowed.
  Status render(FrameDescription& frame, FrameImage& image, Profiler& profiler);

  // The first thing along the camera ray through image point (x, y) (pixels,
  // 0.5 = the first pixel's centre) of `frame`, which must be the frame this
  // renderer rendered last (its surfaces are the ones committed then).
  PickHit pick(const FrameDescription& frame, float x, float y) const;

  // The fraction of the current (or last) render's tiles done, over all its
  // passes and samples; safe to read from another thread while render() runs.
  float progress() const;
  // Asks render() to stop, from another thread: its remaining tiles are
  // skipped and it returns the error "cancelled" (the image is incomplete).
  // Holds until resetCancel(), so that a cancel just before a render
  // starts stops it too; the caller resets before the render it may cancel.
  void cancel();
  void resetCancel();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nimbus
