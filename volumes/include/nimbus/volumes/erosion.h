// Live editing of a volume actor's voxels (paper 002: a surgical
// simulator's burr erodes bone while the volume is displayed).
//
// The tool and the renderer never touch the same voxels at the same time.
// A tool (on its own thread, at its own rate: the paper's haptic loop runs
// at 1 kHz) submits burrs to the actor's VolumeEdits queue, which holds
// them under a lock taken only to push or to take the queue. The engine's
// update phase (the "volumeEdits" system, on the frame thread) applies
// every burr submitted so far to the grid, before the frame's view and
// render, and tells the grid which voxels changed (VolumeGrid::changed),
// so derived data (bricks, empty flags, gradients) is updated only there.
//
// Consistency: every frame shows the state after a prefix of the submitted
// burrs, never a partly applied one, so no frame mixes two states; a burr
// submitted before a frame's update phase starts is in that frame (edit to
// display: one frame). The tool never waits for a render and the renderer
// never waits for the tool. When burrs come faster than frames, a frame
// applies all of them (the cost grows with the edited region, not the
// volume); at most kMaxPending wait, and submit() refuses more.
//
// An editable actor's value range is fixed when it is made (the data's
// range as loaded, VolumeActor::valueRange): erosion moves values towards
// `emptyValue`, inside that range, so edits never rebuild the transfer
// function's tables.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/volumes/volume_grid.h"

namespace nimbus {

// A spherical burr with a smooth edge. Where it reaches, a voxel's value v
// moves towards the empty value e: v' = v + s w(d) (e - v), with s the
// strength and w(d) = 1 for d <= radius - falloff, falling smoothly
// (smoothstep) to 0 at d = radius.
struct Burr {
  vec3 centre{0.0f};      // volume space, metres (VolumeGrid::indexToVolume)
  float radius = 0.0f;    // metres
  float falloff = 0.0f;   // metres, in [0, radius]: the width of the soft edge
  float strength = 1.0f;  // in (0, 1]: the share of the material removed at full weight
};

// Applies `burr` to `grid` and returns the box of voxels written; empty
// when it misses the grid or cannot act (radius not positive, a field not
// finite, strength not positive). Falloff is clamped to [0, radius] and
// strength to at most 1. Does not call grid.changed() (VolumeEdits does).
GridBox erode(VolumeGrid& grid, const Burr& burr, float emptyValue);

// A scripted tool: a burr moved along a polyline of (time, centre) keys and
// applied `rate` times a second, at times k / rate from the first key's
// time to the last. The state at scene time t is the data as loaded with
// every burr up to t applied, whatever frames came before (the volumeEdits
// system rewinds to the loaded data when time goes back).
struct ErosionPath {
  struct Key {
    double time;  // seconds
    vec3 centre;  // volume space, metres
  };
  std::vector<Key> keys;  // times increasing
  float radius = 0.002f, falloff = 0.0005f, strength = 0.3f;
  double rate = 100.0;  // burrs per second
  static constexpr size_t kMaxBurrs = 1000000;  // a longer path is refused by the scene parser, and cut here
  // How many burrs have times <= t; the burr k.
  size_t countUntil(double t) const;
  Burr burr(size_t k) const;
};

struct VolumeActor;

// Where a world-space ray first meets an actor's material, for aiming a
// tool (the editor's drill): the first point where the data crosses the
// actor's first isosurface, or, without one, where the transfer
// function's opacity first reaches `alphaThreshold`; in volume space
// (metres), nullopt when the ray meets none. `worldFromVolume` is the
// actor's placement (its Transform).
std::optional<vec3> firstHit(const VolumeActor& actor, const mat4& worldFromVolume, const Ray& worldRay,
                             float alphaThreshold = 0.05f);

class VolumeEdits {
 public:
  static constexpr size_t kMaxPending = size_t(1) << 20;

  VolumeEdits(std::shared_ptr<VolumeGrid> grid, float emptyValue) : grid_(std::move(grid)), empty_(emptyValue) {}

  // Any thread. False (and nothing queued) when kMaxPending burrs wait.
  bool submit(const Burr& burr);
  size_t pending() const;
  // Any thread: the data's value at a volume-space point (metres,
  // trilinear, clamped to the grid) as the last frame's edits left it,
  // for a simulation that reads the volume (a haptic tool's contact force)
  // while frames render. Edits wait for readers, never the renderer.
  float sample(const vec3& volumePosition) const;

  // The frame thread (the volumeEdits system): applies every burr
  // submitted so far, in order, then grid.changed(the box they wrote).
  // Returns how many it applied.
  size_t apply();
  uint64_t applied() const { return applied_; }    // frame thread
  uint64_t refused() const;                         // submit() calls refused, any thread

  const std::shared_ptr<VolumeGrid>& grid() const { return grid_; }
  float emptyValue() const { return empty_; }

  // The frame thread: brings a scripted path's burrs to scene time t
  // (rewinding to the loaded data, with what the tools did, when t went
  // back). Returns how many burrs it applied.
  size_t followPath(const ErosionPath& path, double t);
  // Bytes of the copy of the loaded data a path keeps to rewind to (0
  // until a path is followed). Frame thread.
  size_t rewindBytes() const { return loaded_ ? loaded_->voxelCount() * sizeof(float) : 0; }

 private:
  std::shared_ptr<const VolumeGrid> loaded_;  // the data as loaded (for rewinding a path)
  size_t pathDone_ = 0;                       // the path's burrs applied
  mutable std::mutex mutex_;         // the queue
  mutable std::shared_mutex voxels_;  // writing the voxels (apply, followPath) against sample()
  std::vector<Burr> queue_;
  uint64_t refused_ = 0;
  std::shared_ptr<VolumeGrid> grid_;
  float empty_;
  uint64_t applied_ = 0;
};

}  // namespace nimbus
