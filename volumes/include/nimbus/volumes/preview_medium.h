// The preview render modes of a volume actor in a scene (ShearWarp and
// IsoVisible): their orthographic renderers (shear_warp.h, visible_iso.h)
// run once per frame in prepare() for a parallel projection along the
// direction from the camera to the volume's centre; each pixel's ray then
// finds the projection's first visible sample by marching against its
// depth map, and emits one layer there. Exact for orthographic views; for
// the scene's perspective camera it is the fast approximation these
// previews are for (the paper's methods have no perspective form).
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "nimbus/engine/medium.h"
#include "nimbus/volumes/shear_warp.h"
#include "nimbus/volumes/volume_medium.h"

namespace nimbus {

class PreviewMedium final : public Medium {
 public:
  using Renderer = std::function<ShearWarpImage(const OrthoView&)>;
  PreviewMedium(VolumeFrameData data, std::string kind, Renderer render);
  std::string_view kind() const override { return kind_; }
  Aabb bounds() const override { return bounds_; }
  void prepare(const CameraView& view, const float* surfaceDepth, const std::shared_ptr<const SunVisibility>& sun) override;
  void segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const override;
  // The previews answer only the camera's pixels: they cast no sun shadows.
  bool castsShadows() const override { return false; }
  float opticalDepth(const Ray&, float, float) const override { return 0.0f; }
  // volumes/previewPixels: pixels of the parallel projection the volume
  // covers; volumes/samples: the shear-warp's classified slice samples.
  void report(Profiler& profiler) const override;

 private:
  VolumeFrameData data_;
  std::string kind_;
  Renderer render_;
  mat4 volumeFromWorld_{1.0f};
  mat4 worldFromVolume_{1.0f};
  Aabb bounds_;
  OrthoView view_;
  vec3 right_{1, 0, 0}, up_{0, 1, 0};
  ShearWarpImage image_;
};

}  // namespace nimbus
