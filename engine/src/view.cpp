#include "nimbus/engine/view.h"

namespace nimbus {

RayBasis CameraView::basis() const {
  RayBasis b;
  b.origin = position;
  b.rotation = glm::mat3_cast(rotation);
  const float tanHalf = std::tan(0.5f * verticalFovRadians);
  b.xScale = 2.0f * tanHalf * aspect() / float(width);
  b.xOffset = -tanHalf * aspect();
  b.yScale = -2.0f * tanHalf / float(height);
  b.yOffset = tanHalf;
  return b;
}

Ray CameraView::ray(float px, float py) const { return Ray{position, basis().direction(px, py)}; }

}  // namespace nimbus
