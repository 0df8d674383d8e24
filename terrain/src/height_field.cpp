#include "nimbus/terrain/height_field.h"

#include <algorithm>
#include <cmath>

#include "nimbus/engine/check.h"

namespace nimbus {

bool isPowerOfTwoPlusOne(int n) { return n >= 3 && ((n - 1) & (n - 2)) == 0; }

HeightField::HeightField(int size, vec2 spacing, std::vector<float> heights, std::string source)
    : size_(size), spacing_(spacing), sourceSize_(size), heights_(std::move(heights)), source_(std::move(source)) {
  NIMBUS_CHECK_MSG(isPowerOfTwoPlusOne(size), "height field size " << size << " is not 2^n + 1");
  NIMBUS_CHECK_EQ(heights_.size(), size_t(size) * size_t(size));
  NIMBUS_CHECK(spacing.x > 0.0f && spacing.y > 0.0f);
  while ((1 << levels_) < size - 1) ++levels_;
  const auto [lo, hi] = std::minmax_element(heights_.begin(), heights_.end());
  min_ = *lo;
  max_ = *hi;
}

float HeightField::sample(float gi, float gj) const {
  const float mx = float(size_ - 1);
  gi = std::clamp(gi, 0.0f, mx);
  gj = std::clamp(gj, 0.0f, mx);
  const int i0 = std::min(int(gi), size_ - 2), j0 = std::min(int(gj), size_ - 2);
  const float fx = gi - float(i0), fy = gj - float(j0);
  const float a = at(i0, j0), b = at(i0 + 1, j0), c = at(i0, j0 + 1), d = at(i0 + 1, j0 + 1);
  return (1.0f - fy) * ((1.0f - fx) * a + fx * b) + fy * ((1.0f - fx) * c + fx * d);
}

vec3 HeightField::normal(int i, int j) const {
  const int i0 = std::max(0, i - 1), i1 = std::min(size_ - 1, i + 1);
  const int j0 = std::max(0, j - 1), j1 = std::min(size_ - 1, j + 1);
  const float dx = (at(i1, j) - at(i0, j)) / (float(i1 - i0) * spacing_.x);
  const float dz = (at(i, j1) - at(i, j0)) / (float(j1 - j0) * spacing_.y);
  return glm::normalize(vec3(-dx, 1.0f, -dz));
}

HeightField resampleToPowerOfTwoPlusOne(int w, int h, const std::vector<float>& values, vec2 spacing,
                                        std::string source) {
  NIMBUS_CHECK(w >= 2 && h >= 2 && values.size() == size_t(w) * size_t(h));
  int n = 3;
  while (n < std::max(w, h)) n = 2 * n - 1;
  if (n == w && n == h) return HeightField(n, spacing, values, std::move(source));
  std::vector<float> out(size_t(n) * size_t(n));
  const float sx = float(w - 1) / float(n - 1), sy = float(h - 1) / float(n - 1);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const float x = float(i) * sx, y = float(j) * sy;
      const int x0 = std::min(int(x), w - 2), y0 = std::min(int(y), h - 2);
      const float fx = x - float(x0), fy = y - float(y0);
      auto v = [&](int a, int b) { return values[size_t(b) * size_t(w) + size_t(a)]; };
      out[size_t(j) * size_t(n) + size_t(i)] =
          (1.0f - fy) * ((1.0f - fx) * v(x0, y0) + fx * v(x0 + 1, y0)) + fy * ((1.0f - fx) * v(x0, y0 + 1) + fx * v(x0 + 1, y0 + 1));
    }
  const vec2 newSpacing = spacing * vec2(float(w - 1), float(h - 1)) / float(n - 1);
  HeightField field(n, newSpacing, std::move(out), std::move(source));
  field.sourceSize_ = glm::ivec2(w, h);
  return field;
}

}  // namespace nimbus
