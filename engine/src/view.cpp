#include "nimbus/engine/view.h"

namespace nimbus {

Ray CameraView::ray(float px, float py) const {
  const float tanHalf = std::tan(0.5f * verticalFovRadians);
  const float sx = (2.0f * px / float(width) - 1.0f) * tanHalf * aspect();
  const float sy = (1.0f - 2.0f * py / float(height)) * tanHalf;
  const vec3 local = glm::normalize(vec3(sx, sy, -1.0f));
  return Ray{position, glm::normalize(rotation * local)};
}

}  // namespace nimbus
