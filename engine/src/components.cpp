#include "nimbus/engine/components.h"

#include <glm/gtc/matrix_transform.hpp>

namespace nimbus {

mat4 Transform::matrix() const {
  mat4 m = glm::translate(mat4(1.0f), position) * glm::mat4_cast(rotation);
  return glm::scale(m, scale);
}

}  // namespace nimbus
