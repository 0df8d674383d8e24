// The ShearWarp render mode of a volume actor in a scene: the binary
// shear-warp preview (shear_warp.h) computed once per frame in prepare()
// for a parallel projection along the direction from the camera to the
// volume's centre, then looked up per pixel as one layer at the depth of
// the first visible sample. Exact for orthographic views; for the scene's
// perspective camera it is the fast approximation the preview is for (the
// paper's method has no perspective form). The same masks serve every
// frame; small turns of the view shear them incrementally.
#pragma once

#include <memory>

#include "nimbus/engine/medium.h"
#include "nimbus/volumes/shear_warp.h"
#include "nimbus/volumes/volume_medium.h"

namespace nimbus {

class ShearWarpMedium final : public Medium {
 public:
  ShearWarpMedium(VolumeFrameData data, std::shared_ptr<BinaryShearWarp> shearWarp);
  std::string_view kind() const override { return "volumeShearWarp"; }
  Aabb bounds() const override { return bounds_; }
  void prepare(const CameraView& view) override;
  void segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const override;

 private:
  VolumeFrameData data_;
  std::shared_ptr<BinaryShearWarp> shearWarp_;
  mat4 volumeFromWorld_{1.0f};
  mat4 worldFromVolume_{1.0f};
  Aabb bounds_;
  OrthoView view_;
  vec3 right_{1, 0, 0}, up_{0, 1, 0};
  ShearWarpImage image_;
};

}  // namespace nimbus
