#include "nimbus/volumes/preview_medium.h"

#include <algorithm>

#include <glm/gtc/matrix_transform.hpp>

namespace nimbus {

PreviewMedium::PreviewMedium(VolumeFrameData data, std::string kind, Renderer render)
    : data_(std::move(data)), kind_(std::move(kind)), render_(std::move(render)) {
  const VolumeGrid& g = *data_.actor.grid;
  // worldFromIndex = placement * translate(-extent/2) * scale(spacing); volume space drops the last two.
  worldFromVolume_ = data_.worldFromIndex * glm::scale(mat4(1.0f), 1.0f / g.spacing()) *
                     glm::translate(mat4(1.0f), 0.5f * g.extent());
  volumeFromWorld_ = glm::inverse(worldFromVolume_);
  bounds_ = transformAabb(data_.worldFromIndex, Aabb{vec3(0.0f), vec3(g.dims() - 1)});
}

void PreviewMedium::prepare(const CameraView& camera, const float*, const std::shared_ptr<const SunVisibility>&) {
  const VolumeGrid& g = *data_.actor.grid;
  const vec3 eye = vec3(volumeFromWorld_ * vec4(camera.position, 1.0f));
  vec3 dir = -eye;  // towards the centre, the origin of volume space
  if (glm::length(dir) < 1e-9f) dir = vec3(mat3(volumeFromWorld_) * camera.forward());
  view_.direction = glm::normalize(dir);
  vec3 up = glm::normalize(mat3(volumeFromWorld_) * camera.up());
  if (std::abs(glm::dot(up, view_.direction)) > 0.99f) up = std::abs(view_.direction.y) < 0.9f ? vec3(0, 1, 0) : vec3(1, 0, 0);
  view_.up = up;
  right_ = glm::normalize(glm::cross(view_.direction, up));
  up_ = glm::cross(right_, view_.direction);
  // One final pixel per voxel across the volume's diagonal.
  const float pixel = std::min({g.spacing().x, g.spacing().y, g.spacing().z});
  const int size = int(std::ceil(glm::length(g.extent()) / pixel)) + 2;
  view_.pixelSize = pixel;
  view_.width = view_.height = size;
  view_.center = vec3(0.0f);
  image_ = render_(view_);
}

void PreviewMedium::report(Profiler& profiler) const {
  profiler.counter("volumes/previewPixels", double(std::count_if(image_.alpha.begin(), image_.alpha.end(), [](float a) { return a > 0.0f; })));
  profiler.counter("volumes/samples", double(image_.samples));
}

void PreviewMedium::segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  const VolumeGrid& g = *data_.actor.grid;
  const vec3 o = vec3(volumeFromWorld_ * vec4(ray.ray.origin, 1.0f));
  const vec3 d = mat3(volumeFromWorld_) * ray.ray.direction;  // t stays in world metres
  float t0, t1;
  const Aabb box{-0.5f * g.extent(), 0.5f * g.extent()};
  if (!intersectAabb(Ray{o, d}, box, tMin, tMax, t0, t1)) return;
  // Find where this (perspective) ray meets the first visible sample of the
  // parallel projection: march it through the box against the projection's
  // first-hit depth map (a point is behind the surface when its depth along
  // the view reaches the map's), then bisect the crossing. Image pixel
  // (x, y) is the parallel ray through x right + y up (volume centre = 0).
  auto project = [&](const vec3& p, float& x, float& y) {
    x = glm::dot(p, right_) / view_.pixelSize + 0.5f * float(view_.width) - 0.5f;
    y = 0.5f * float(view_.height) - glm::dot(p, up_) / view_.pixelSize - 0.5f;
  };
  auto lookup = [&](const vec3& p, vec3* color, float* alpha) {
    float x, y;
    project(p, x, y);
    const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= view_.width || y0 + 1 >= view_.height) return INFINITY;
    const float fx = x - float(x0), fy = y - float(y0);
    auto at = [&](int dx, int dy) { return size_t(y0 + dy) * size_t(view_.width) + size_t(x0 + dx); };
    if (color) {
      *color = glm::mix(glm::mix(image_.color[at(0, 0)], image_.color[at(1, 0)], fx),
                        glm::mix(image_.color[at(0, 1)], image_.color[at(1, 1)], fx), fy);
      *alpha = glm::mix(glm::mix(image_.alpha[at(0, 0)], image_.alpha[at(1, 0)], fx),
                        glm::mix(image_.alpha[at(0, 1)], image_.alpha[at(1, 1)], fx), fy);
    }
    float depth = INFINITY;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) depth = std::min(depth, image_.depth[at(dx, dy)]);
    return depth;
  };
  auto behind = [&](float t) {
    const vec3 p = o + t * d;
    return glm::dot(p, view_.direction) >= lookup(p, nullptr, nullptr);
  };
  constexpr int kSteps = 48;
  float lo = t0, hi = -1.0f;
  for (int i = 1; i <= kSteps; ++i) {
    const float t = t0 + (t1 - t0) * float(i) / float(kSteps);
    if (behind(t)) {
      hi = t;
      break;
    }
    lo = t;
  }
  if (hi < 0.0f) return;  // the ray passes beside everything visible
  if (behind(t0)) hi = lo = t0;
  for (int i = 0; i < 8; ++i) {
    const float mid = 0.5f * (lo + hi);
    (behind(mid) ? hi : lo) = mid;
  }
  const float t = hi;
  vec3 color(0.0f);
  float alpha = 0.0f;
  lookup(o + t * d, &color, &alpha);
  if (alpha <= 0.0f) return;
  MediumSegment layer;
  layer.tNear = layer.tFar = t;  // inside the box, before the surface
  layer.opticalDepth = float(-std::log1p(-std::min(double(alpha), TransferFunction::kMaxAlpha)));
  layer.radiance = color * data_.actor.emission;
  out.push_back(layer);
}

}  // namespace nimbus
