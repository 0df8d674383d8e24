#include "nimbus/volumes/volume_medium.h"

#include "nimbus/engine/hash.h"
#include "nimbus/volumes/bricks.h"
#include "nimbus/volumes/series_store.h"
#include "nimbus/volumes/temporal_buffer.h"
#include "nimbus/volumes/trle.h"

#include "simd.h"

#include <algorithm>

namespace nimbus {

namespace {

// Where segments go: straight out, or, when the ray is the medium's alone,
// composited front to back into one segment (exact: nothing else will be
// interleaved). Also tracks the medium's own transmittance for early ray
// termination.
class Emitter {
 public:
  Emitter(std::vector<MediumSegment>& out, bool merge) : out_(out), merge_(merge) {}
  ~Emitter() {
    if (merge_ && started_) {
      merged_.radiance = vec3(radiance_);
      merged_.opticalDepth = float(std::min(depth_, 1.0e30));
      out_.push_back(merged_);
    }
  }
  void emit(const MediumSegment& s) {
    if (s.opticalDepth <= 0.0f && s.radiance == vec3(0.0f)) return;  // contributes nothing
    if (merge_) {
      if (!started_) {
        started_ = true;
        merged_.tNear = s.tNear;
      }
      merged_.tFar = s.tFar;
      radiance_ += double(transmittance_) * dvec3(s.radiance);
      depth_ += s.opticalDepth;
    } else {
      out_.push_back(s);
    }
    transmittance_ *= std::exp(-s.opticalDepth);  // float exp: only used for termination and merging
  }
  float transmittance() const { return transmittance_; }

 private:
  std::vector<MediumSegment>& out_;
  bool merge_;
  bool started_ = false;
  MediumSegment merged_;
  dvec3 radiance_{0.0};
  double depth_ = 0.0;
  float transmittance_ = 1.0f;
};

// A 3D DDA's next cell boundary: the axis of the smallest of tNext (ties
// and NaNs as x < y ? (x < z ? 0 : 2) : (y < z ? 1 : 2)) and its t, then
// the step across it, with selects in registers instead of branches.
struct Crossing {
  int axis;
  float t;
};
inline Crossing nextCrossing(const vec3& tNext) {
  const bool xy = tNext.x < tNext.y;
  const float tc = xy ? tNext.x : tNext.y;
  const bool z = !(tc < tNext.z);
  return Crossing{z ? 2 : (xy ? 0 : 1), z ? tNext.z : tc};
}
inline void stepAcross(int axis, vec3& tNext, const vec3& tDelta, glm::ivec3& cell, const glm::ivec3& step) {
  tNext.x = axis == 0 ? tNext.x + tDelta.x : tNext.x;
  tNext.y = axis == 1 ? tNext.y + tDelta.y : tNext.y;
  tNext.z = axis == 2 ? tNext.z + tDelta.z : tNext.z;
  cell.x += axis == 0 ? step.x : 0;
  cell.y += axis == 1 ? step.y : 0;
  cell.z += axis == 2 ? step.z : 0;
}

float opticalDepthOfAlpha(float alpha) { return float(-std::log1p(-std::min(double(alpha), TransferFunction::kMaxAlpha))); }

}  // namespace

VolumeMedium::VolumeMedium(VolumeFrameData data) : data_(std::move(data)) {
  indexFromWorld_ = glm::inverse(data_.worldFromIndex);
  indexFromWorldLinear_ = mat3(indexFromWorld_);
  normalToWorld_ = glm::transpose(indexFromWorldLinear_);  // gradients are covectors
  const VolumeGrid& g = *data_.actor.grid;
  bounds_ = transformAabb(data_.worldFromIndex, Aabb{vec3(0.0f), vec3(g.dims() - 1)});
  cameraIndex_ = vec3(indexFromWorld_ * vec4(0.0f, 0.0f, 0.0f, 1.0f));
  // The bubble model's kappa is per unit of gradient relative to the data
  // range, so 8-bit and float data of one anatomy look alike. The range is
  // the actor's fixed one when it has one (live-edited and time-varying
  // actors: the voxels change, their scale does not).
  const float range = data_.actor.valueRange ? data_.actor.valueRange->second - data_.actor.valueRange->first
                                             : g.maxValue() - g.minValue();
  bubbleKappa_ = data_.actor.bubbleOpacity / (range > 0.0f ? range : 1.0f);
  const TransferFunction* tf = data_.actor.transferFunction.get();
  if (data_.actor.mode == VolumeRenderMode::Mip && tf)  // marchMip's mipClearUpTo_
    for (const OpacityPoint& p : tf->opacityPoints())
      if (tf->maxExtinction(-INFINITY, p.value) == 0.0) mipClearUpTo_ = std::max(mipClearUpTo_, p.value);
  const float cut = data_.actor.terminationTransmittance;
  cutDepth_ = cut > 0.0f ? -std::log(double(cut)) : INFINITY;
  // The shading fade's scale (lighting()): the gradient volume's largest
  // magnitude; for live central differences, and for a time-varying
  // actor's gradient volume, the value range (fixed: a frame's largest
  // magnitude would change the look of voxels that did not change, and
  // flicker); for the opacity's differences 1.
  const bool fixedRange = data_.actor.series != nullptr;
  gradientScale_ = data_.gradients && !fixedRange ? data_.gradients->maxMagnitude
                   : data_.gradients || data_.actor.shadingGradient == ShadingGradient::LiveCentral
                       ? (range > 0.0f ? range : 1.0f)
                       : 1.0f;
  for (const CuttingPlane& c : data_.actor.cuttingPlanes) {
    const vec3 n = glm::normalize(c.normal);
    // dot(n, p_volume) > offset with p_volume = p_index * spacing - extent / 2.
    planes_.push_back(vec4(n * g.spacing(), c.offset + glm::dot(n, 0.5f * g.extent())));
  }
  if (const std::optional<Aabb>& box = data_.actor.selectRegion) {
    // The selected region as six planes, each cutting away what lies beyond one face.
    for (int axis = 0; axis < 3; ++axis) {
      vec3 n(0.0f);
      n[axis] = 1.0f;
      if (box->max[axis] < 1e29f) planes_.push_back(vec4(n * g.spacing(), box->max[axis] + 0.5f * g.extent()[axis]));
      if (box->min[axis] > -1e29f) planes_.push_back(vec4(-n * g.spacing(), -box->min[axis] - 0.5f * g.extent()[axis]));
    }
  }
}

std::string_view VolumeMedium::kind() const {
  if (data_.reference) return "volumeReference";
  switch (data_.actor.mode) {
    case VolumeRenderMode::Dvr: return data_.actor.shading ? "volumeShadedDvr" : "volumeDvr";
    case VolumeRenderMode::Isosurface: return "volumeIsosurface";
    case VolumeRenderMode::Mixed: return "volumeMixed";
    case VolumeRenderMode::Mip: return "volumeMip";
    case VolumeRenderMode::Lmip: return "volumeLmip";
    case VolumeRenderMode::Bubble: return "volumeBubble";
    case VolumeRenderMode::ShearWarp: return "volumeShearWarp";
    case VolumeRenderMode::IsoVisible: return "volumeIsoVisible";
  }
  return "volume";
}

void VolumeMedium::report(Profiler& profiler) const {
  profiler.counter("volumes/samples", double(samplesTaken()));
  if (data_.table) profiler.counter("volumes/lookups", double(lookups_.total()));  // only a table is looked up
  if (data_.actor.emptySpaceSkipping && data_.emptyBricks)
    profiler.counter("volumes/bricksWalked", double(bricks_.total()));  // empty-space skipping's walk, over all rays
  if (data_.temporal) {
    profiler.counter("volumes/tbufferReused", double(data_.temporal->reused()));
    profiler.counter("volumes/tbufferRecast", double(data_.temporal->recast()));
    profiler.counter("volumes/tbufferBypassed", data_.temporal->fellBack() ? 1.0 : 0.0);  // the low-coherence fallback
    profiler.counter("volumes/tbufferAhead", double(data_.temporal->ahead()));  // batch: answers made for later frames
  }
}

void VolumeMedium::prepare(const CameraView& view, const float*, const std::shared_ptr<const SunVisibility>&) {
  cameraWorld_ = view.position;
  cameraIndex_ = vec3(indexFromWorld_ * vec4(view.position, 1.0f));
  if (!data_.temporal) return;
  const VolumeActor& a = data_.actor;
  TemporalFrame f;
  f.key = temporalKey(view);
  f.width = view.width;
  f.height = view.height;
  if (a.series) {
    f.series = a.series->series();
    f.frame = a.series->frame();
  } else {
    f.grid = a.grid;  // held, so that no other grid takes its address while the key names it
  }
  f.leaping = a.temporalLeaping;
  f.fallback = a.temporalFallback;
  // A brick's samples read 1 voxel beyond its cells for the trilinear and
  // gradient stencils (2 for live and 5^3 gradients), and a segment's far
  // sample lies up to a step (in voxels, at most stepVoxels) further.
  f.stencil = 2 + int(std::ceil(a.stepVoxels));
  // What a brick state's range must avoid to contribute nothing: the same
  // test as empty-space skipping (isosurface values included). MIP and the
  // bubble model (opacity from gradients) see every value.
  // The regression's filtered values (regressionBlend) can leave a brick's
  // raw range: no brick is empty for them.
  const bool volumeTerm = a.mode == VolumeRenderMode::Dvr || a.mode == VolumeRenderMode::Mixed;
  const bool isoTerm = a.mode == VolumeRenderMode::Isosurface || a.mode == VolumeRenderMode::Mixed;
  const bool filtered = data_.gradients && !data_.gradients->filtered.empty();
  if ((volumeTerm || isoTerm) && !filtered) {
    std::vector<float> isos;
    if (isoTerm)
      for (const Isosurface& iso : a.isosurfaces) isos.push_back(iso.value);
    f.empty = [volumeTerm, isos, tf = a.transferFunction, table = data_.table](float lo, float hi) {
      for (const float v : isos)
        if (v >= lo && v <= hi) return false;
      return !volumeTerm || rangeEmpty(lo, hi, *tf, table.get());
    };
  }
  data_.temporal->begin(f);
  // Batch over a store: the changes of this span ahead of the frame, read
  // once for the span (again only when the frame goes back before them).
  const auto* store = dynamic_cast<const StreamedSeries*>(f.series.get());
  if (store && batchable() && data_.temporal->active()) {
    const SeriesWindow* w = data_.temporal->window().get();
    if (!w || w->span != f.frame / store->spanFrames() || w->from > f.frame) data_.temporal->setWindow(store->window(f.frame));
  }
}

uint64_t VolumeMedium::temporalKey(const CameraView& view) const {
  const VolumeActor& a = data_.actor;
  Hasher h;
  h.add(view.position).add(view.rotation).add(view.verticalFovRadians).add(view.nearPlane).add(view.farPlane);
  h.add(view.width).add(view.height).add(view.subpixel);
  h.add(data_.worldFromIndex).add(data_.stepWorld).add(data_.unitDistance).add(data_.voxelWorld).add(data_.reference);
  h.add(data_.table.get()).add(data_.gradients.get()).add(a.transferFunction->hash());
  h.add(data_.sun.present).add(data_.sun.directionToSun).add(data_.sun.irradiance).add(data_.sun.angularRadius);
  h.add(data_.sky.irradiance(vec3(0.0f, 1.0f, 0.0f))).add(data_.sky.irradiance(vec3(0.0f, -1.0f, 0.0f)));
  h.add(a.mode).add(a.classification).add(a.stepVoxels).add(a.tableResolution).add(a.exactSubdivisions);
  h.add(a.terminationTransmittance).add(a.emptySpaceSkipping).add(a.emission).add(a.shading).add(a.gradient).add(a.packedGradients);
  h.add(a.regressionBlend).add(a.specular).add(a.shadingGradient).add(a.headlight).add(a.approximateSqrt);
  h.add(a.lmipThreshold).add(a.bubbleOpacity).add(a.bubbleIsosurface).add(a.roiThreshold).add(a.temporalLeaping);
  h.add(a.temporalBatch);
  for (const Isosurface& iso : a.isosurfaces) h.add(iso.value).add(iso.color).add(iso.opacity);
  for (const CuttingPlane& c : a.cuttingPlanes) h.add(c.normal).add(c.offset);
  if (a.valueRange) h.add(a.valueRange->first).add(a.valueRange->second);
  if (a.selectRegion) h.add(a.selectRegion->min).add(a.selectRegion->max);  // selectValues: in the TF's hash
  if (!a.series) h.add(a.grid.get()).add(a.grid->version());  // a static actor's data (a series' frame is begin()'s)
  // The scales taken from the whole grid (the shading fade's, the bubble
  // model's). A static actor's follow from its grid's version, a series
  // actor's from its fixed range; hashed so that no later change of either
  // rule can make kept pixels stale unnoticed.
  h.add(gradientScale_).add(bubbleKappa_);
  return h.value;
}

bool VolumeMedium::clip(const PixelRay& ray, float tMin, float tMax, Ray3& r, float& t0, float& t1) const {
  r.o = ray.ray.origin == cameraWorld_ ? cameraIndex_ : vec3(indexFromWorld_ * vec4(ray.ray.origin, 1.0f));
  r.d = indexFromWorldLinear_ * ray.ray.direction;
  const Aabb box{vec3(0.0f), vec3(data_.actor.grid->dims() - 1)};
  if (!intersectAabb(Ray{r.o, r.d}, box, tMin, tMax, t0, t1)) return false;
  for (const vec4& p : planes_) {
    const float nd = glm::dot(vec3(p), r.d), no = glm::dot(vec3(p), r.o) - p.w;
    if (std::abs(nd) < 1e-20f) {
      if (no > 0.0f) return false;
      continue;
    }
    const float tc = -no / nd;
    if (nd > 0.0f)
      t1 = std::min(t1, tc);
    else
      t0 = std::max(t0, tc);
  }
  return t1 > t0;
}

float VolumeMedium::value(const vec3& p) const {
  const GradientVolume* g = data_.gradients.get();
  if (g && !g->filtered.empty()) return g->sampleRegression(p, data_.actor.regressionBlend);
  return data_.actor.grid->sample(p);
}

bool VolumeMedium::hasGradient() const {
  return data_.gradients || data_.actor.shadingGradient != ShadingGradient::Precomputed;
}

vec3 VolumeMedium::gradientAt(const vec3& p) const {
  const VolumeActor& a = data_.actor;
  const VolumeGrid& g = *a.grid;
  const vec3 x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
  switch (a.shadingGradient) {
    case ShadingGradient::LiveCentral:
      return 0.5f * vec3(g.sample(p + x) - g.sample(p - x), g.sample(p + y) - g.sample(p - y), g.sample(p + z) - g.sample(p - z));
    case ShadingGradient::LiveOpacity: {
      const TransferFunction& tf = *a.transferFunction;
      const float a0 = float(tf.alpha(g.sample(p)));
      return vec3(float(tf.alpha(g.sample(p + x))) - a0, float(tf.alpha(g.sample(p + y))) - a0,
                  float(tf.alpha(g.sample(p + z))) - a0);
    }
    case ShadingGradient::Precomputed:
      break;
  }
  return data_.gradients ? data_.gradients->sampleGradient(p) : vec3(0.0f);
}

vec3 VolumeMedium::paperLight(const vec3& g, const vec3& viewDir) const {
  const vec3 ambient = data_.sky.irradiance(-viewDir) * (1.0f / kPi);
  vec3 direct(0.0f), towardsLight(0.0f);
  if (data_.actor.headlight) {
    towardsLight = -viewDir;
    direct = (data_.sun.present ? data_.sun.irradiance : vec3(kPi)) * (1.0f / kPi);
  } else if (data_.sun.present) {
    towardsLight = data_.sun.directionToSun;
    direct = data_.sun.irradiance * (1.0f / kPi);
  }
  const float x = glm::dot(g, g);
  if (!(x > 0.0f)) return ambient + direct;
  // |g| exactly, or as the paper's combiners did (no square root in them).
  const float strength = data_.actor.approximateSqrt ? 0.375f + 0.75f * x - 0.125f * x * x : std::sqrt(x);
  // g . L, un-normalised (|g| (n . L)); the surface faces against the
  // opacity's rise, n = -g / |g|, moved to world space as a covector.
  const vec3 w = normalToWorld_ * g;
  const float wl = glm::length(w);
  const float gl = wl > 0.0f ? std::sqrt(x) * std::max(0.0f, glm::dot(-w / wl, towardsLight)) : 0.0f;
  return ambient * strength + direct * gl;
}

vec3 VolumeMedium::lighting(const vec3& gradientIndex, const vec3& viewDir, float& specular) const {
  specular = 0.0f;
  const float flatWeight = 0.5f;
  const vec3 flat = (data_.sky.irradiance(-viewDir) + flatWeight * data_.sun.irradiance) * (1.0f / kPi);
  const float gl = glm::length(gradientIndex);
  const float gmax = gradientScale_;
  // Homogeneous regions have no normal: fade to flat lighting as |g| -> 0.
  const float w = std::clamp(gl / (0.05f * gmax + 1e-30f), 0.0f, 1.0f);
  if (w <= 0.0f) return flat;
  vec3 n = normalToWorld_ * gradientIndex;
  const float nl = glm::length(n);
  if (!(nl > 0.0f)) return flat;
  n /= nl;
  if (glm::dot(n, viewDir) > 0.0f) n = -n;  // two-sided: face the viewer
  vec3 e = data_.sky.irradiance(n);
  if (data_.sun.present) {
    const vec3& l = data_.sun.directionToSun;
    e += data_.sun.irradiance * std::max(0.0f, glm::dot(n, l));
    const vec3 h = glm::normalize(l - viewDir);
    const float nh = std::max(0.0f, glm::dot(n, h));
    const float nh2 = nh * nh, nh4 = nh2 * nh2, nh8 = nh4 * nh4;
    specular = w * data_.actor.specular * nh8 * nh8 * luminance(data_.sun.irradiance) * (1.0f / kPi);  // exponent 16 (001)
  }
  return glm::mix(flat, e * (1.0f / kPi), w);
}

void VolumeMedium::lightSteps(int n, const float* const g[3], const vec3& viewDir, float* const light[3],
                              float* specular) const {
  // Every line below is an operation of lighting(), in its order (glm's
  // length, dot, mat3 x vec3, normalize and mix spelled out); the branches
  // that return the flat light become blends.
  const float flatWeight = 0.5f;
  const vec3 flat = (data_.sky.irradiance(-viewDir) + flatWeight * data_.sun.irradiance) * (1.0f / kPi);
  const float gden = 0.05f * gradientScale_ + 1e-30f;
  const bool sun = data_.sun.present;
  const vec3 l = data_.sun.directionToSun;
  const vec3 h = sun ? glm::normalize(l - viewDir) : vec3(0.0f);
  const float specularFactor = data_.actor.specular;
  const float lum = luminance(data_.sun.irradiance);
  const vec3 lower = data_.sky.lowerIrradiance(), upper = data_.sky.upperIrradiance();
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f), half = _mm256_set1_ps(0.5f);
  const __m256 invPi = _mm256_set1_ps(1.0f / kPi), signBit = _mm256_set1_ps(-0.0f);
  auto mul = [](__m256 a, __m256 b) { return _mm256_mul_ps(a, b); };
  auto add = [](__m256 a, __m256 b) { return _mm256_add_ps(a, b); };
  auto set = [](float v) { return _mm256_set1_ps(v); };
  auto dot3 = [&](__m256 ax, __m256 ay, __m256 az, __m256 bx, __m256 by, __m256 bz) {
    return add(add(mul(ax, bx), mul(ay, by)), mul(az, bz));
  };
  const mat3& m = normalToWorld_;
  for (int i = 0; i < n; i += 8) {
    const __m256 gx = _mm256_load_ps(g[0] + i), gy = _mm256_load_ps(g[1] + i), gz = _mm256_load_ps(g[2] + i);
    const __m256 gl = _mm256_sqrt_ps(dot3(gx, gy, gz, gx, gy, gz));
    const __m256 w = _mm256_min_ps(_mm256_max_ps(_mm256_div_ps(gl, set(gden)), zero), one);
    __m256 valid = _mm256_cmp_ps(w, zero, _CMP_GT_OQ);
    __m256 nx = add(add(mul(set(m[0][0]), gx), mul(set(m[1][0]), gy)), mul(set(m[2][0]), gz));
    __m256 ny = add(add(mul(set(m[0][1]), gx), mul(set(m[1][1]), gy)), mul(set(m[2][1]), gz));
    __m256 nz = add(add(mul(set(m[0][2]), gx), mul(set(m[1][2]), gy)), mul(set(m[2][2]), gz));
    const __m256 nl = _mm256_sqrt_ps(dot3(nx, ny, nz, nx, ny, nz));
    valid = _mm256_and_ps(valid, _mm256_cmp_ps(nl, zero, _CMP_GT_OQ));
    nx = _mm256_div_ps(nx, nl);
    ny = _mm256_div_ps(ny, nl);
    nz = _mm256_div_ps(nz, nl);
    const __m256 facing = _mm256_and_ps(_mm256_cmp_ps(dot3(nx, ny, nz, set(viewDir.x), set(viewDir.y), set(viewDir.z)), zero, _CMP_GT_OQ), signBit);
    nx = _mm256_xor_ps(nx, facing);  // two-sided: face the viewer
    ny = _mm256_xor_ps(ny, facing);
    nz = _mm256_xor_ps(nz, facing);
    // The sky: mix(lower, upper, 0.5 + 0.5 clamp(n.y, -1, 1)).
    const __m256 wy = add(half, mul(half, _mm256_min_ps(_mm256_max_ps(ny, set(-1.0f)), one)));
    const __m256 wy1 = _mm256_sub_ps(one, wy);
    __m256 er = add(mul(set(lower.r), wy1), mul(set(upper.r), wy));
    __m256 eg = add(mul(set(lower.g), wy1), mul(set(upper.g), wy));
    __m256 eb = add(mul(set(lower.b), wy1), mul(set(upper.b), wy));
    __m256 spec = zero;
    if (sun) {
      const __m256 nlDot = _mm256_max_ps(dot3(nx, ny, nz, set(l.x), set(l.y), set(l.z)), zero);
      er = add(er, mul(set(data_.sun.irradiance.r), nlDot));
      eg = add(eg, mul(set(data_.sun.irradiance.g), nlDot));
      eb = add(eb, mul(set(data_.sun.irradiance.b), nlDot));
      const __m256 nh = _mm256_max_ps(dot3(nx, ny, nz, set(h.x), set(h.y), set(h.z)), zero);
      const __m256 nh2 = mul(nh, nh), nh4 = mul(nh2, nh2), nh8 = mul(nh4, nh4);
      spec = mul(mul(mul(mul(mul(w, set(specularFactor)), nh8), nh8), set(lum)), invPi);
    }
    // mix(flat, e / pi, w), or flat where lighting() returns it.
    const __m256 w1 = _mm256_sub_ps(one, w);
    const __m256 lr = add(mul(set(flat.r), w1), mul(mul(er, invPi), w));
    const __m256 lg = add(mul(set(flat.g), w1), mul(mul(eg, invPi), w));
    const __m256 lb = add(mul(set(flat.b), w1), mul(mul(eb, invPi), w));
    _mm256_store_ps(light[0] + i, _mm256_blendv_ps(set(flat.r), lr, valid));
    _mm256_store_ps(light[1] + i, _mm256_blendv_ps(set(flat.g), lg, valid));
    _mm256_store_ps(light[2] + i, _mm256_blendv_ps(set(flat.b), lb, valid));
    _mm256_store_ps(specular + i, _mm256_and_ps(spec, valid));
  }
}

MediumSegment VolumeMedium::isoLayer(const Isosurface& iso, float alpha, float t, const vec3& p,
                                     const vec3& viewDir) const {
  const vec3 g = gradientAt(p);
  float spec = 0.0f;
  const vec3 light = lighting(g, viewDir, spec);
  alpha = std::clamp(alpha, 0.0f, 1.0f);
  MediumSegment s;
  s.tNear = s.tFar = t;
  s.opticalDepth = opticalDepthOfAlpha(alpha);
  s.radiance = alpha * (iso.color * light + vec3(spec));
  return s;
}

VolumeMedium::BrickWalk::BrickWalk(const VolumeMedium& m, const Ray3& ray, float t0, float t1)
    : b(*m.data_.bricks), empty(*m.data_.emptyBricks), r(ray), end(t1), t(t0) {
  const float size = float(b.cells);
  const vec3 p0 = r.o + t0 * r.d;
  cell = glm::clamp(glm::ivec3(glm::floor(p0 / size)), glm::ivec3(0), b.count - 1);
  for (int a = 0; a < 3; ++a) {
    if (r.d[a] > 0.0f) {
      step[a] = 1;
      tNext[a] = (float(cell[a] + 1) * size - r.o[a]) / r.d[a];
      tDelta[a] = size / r.d[a];
    } else if (r.d[a] < 0.0f) {
      step[a] = -1;
      tNext[a] = (float(cell[a]) * size - r.o[a]) / r.d[a];
      tDelta[a] = -size / r.d[a];
    } else {
      step[a] = 0;
      tNext[a] = INFINITY;
      tDelta[a] = INFINITY;
    }
  }
  // Pad the non-empty intervals so that rounding in the traversal can only
  // keep a step, never skip one that touches a non-empty brick.
  pad = 1e-3f * m.data_.stepWorld;
}

bool VolumeMedium::BrickWalk::next(vec2& out) {
  // The bricks in ray order from the current one; an interval is a run of
  // non-empty bricks, each next one joined while it starts within the pad
  // of the interval's end (across an empty brick the ray only grazes).
  // The walk's state is kept in locals while it walks (a store to `out`
  // could alias the members, which would keep them in memory) and the
  // brick's flag found by stepping its index with the cell.
  if (done) return false;
  glm::ivec3 c = cell;
  vec3 tn = tNext;
  float tIn = t;
  int g = guard, w = walked;
  const ptrdiff_t stride[3] = {step.x, ptrdiff_t(step.y) * b.count.x, ptrdiff_t(step.z) * b.count.x * b.count.y};
  const uint8_t* flag = empty.data() + b.index(c.x, c.y, c.z);
  bool open = false, finished = false;
  vec2 iv = out;
  for (; g < 100000; ++g) {
    const Crossing next = nextCrossing(tn);
    const float tExit = std::min(next.t, end);
    if (!*flag) {
      if (open && iv.y >= tIn - pad) {
        iv.y = tExit + pad;
      } else if (open) {
        break;  // this brick starts the next interval: the walk stays on it
      } else {
        iv = vec2(tIn - pad, tExit + pad);
        open = true;
      }
    } else if (open && tIn - pad > iv.y) {
      break;  // nothing further can join this interval
    }
    if (tExit >= end) {
      finished = true;
      break;
    }
    stepAcross(next.axis, tn, tDelta, c, step);
    if (c[next.axis] < 0 || c[next.axis] >= b.count[next.axis]) {
      finished = true;
      break;
    }
    flag += stride[next.axis];
    ++w;
    tIn = tExit;
  }
  cell = c;
  tNext = tn;
  t = tIn;
  guard = g;
  walked = w;
  done = finished || g >= 100000;
  if (open) out = iv;
  return open;
}

void VolumeMedium::nonEmptyIntervals(const Ray3& r, float t0, float t1, std::vector<vec2>& out) const {
  out.clear();
  BrickWalk walk(*this, r, t0, t1);
  for (vec2 iv; walk.next(iv);) out.push_back(iv);
  bricks_.add(uint64_t(walk.walked));
}

namespace {

// The voxels of a series held in memory at `frame`: the encoding's lookups.
struct EncodedVoxels {
  const TrleSeries& series;
  size_t frame;
  float operator()(size_t v) const { return series.value(v, frame); }
};
// ... of a store at `frame`, ahead of the decoded grid: the span's changes
// read for the batch (SeriesWindow), else the grid's voxel.
struct WindowVoxels {
  const SeriesWindow& window;
  const std::vector<float>& grid;
  uint32_t frame;
  float operator()(size_t v) const {
    float value;
    return window.latest(uint32_t(v), frame, value) ? value : grid[v];
  }
};

// A series read at a frame (batch rendering), interpolated and differenced
// exactly as VolumeGrid::sample and the live gradients do, so a frame reads
// the same bits as the grid decoded at it.
template <class Voxels>
struct SeriesVolume {
  Voxels voxel;
  glm::ivec3 dims;
  vec3 maxIndex;
  ShadingGradient gradient;
  const TransferFunction& tf;
  float at(size_t v) const { return voxel(v); }
  float sample(const vec3& p) const {
    const vec3 q = glm::clamp(p, vec3(0.0f), maxIndex);
    const glm::ivec3 i0 = glm::min(glm::ivec3(q), dims - 2);
    const vec3 f = q - vec3(i0);
    const size_t sy = size_t(dims.x), sz = size_t(dims.x) * size_t(dims.y);
    const size_t v = (size_t(i0.z) * size_t(dims.y) + size_t(i0.y)) * size_t(dims.x) + size_t(i0.x);
    const float c00 = at(v) + f.x * (at(v + 1) - at(v));
    const float c10 = at(v + sy) + f.x * (at(v + sy + 1) - at(v + sy));
    const float c01 = at(v + sz) + f.x * (at(v + sz + 1) - at(v + sz));
    const float c11 = at(v + sz + sy) + f.x * (at(v + sz + sy + 1) - at(v + sz + sy));
    const float c0 = c00 + f.y * (c10 - c00), c1 = c01 + f.y * (c11 - c01);
    return c0 + f.z * (c1 - c0);
  }
  vec3 gradientAt(const vec3& p) const {
    const vec3 x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
    if (gradient == ShadingGradient::LiveOpacity) {
      const float a0 = float(tf.alpha(sample(p)));
      return vec3(float(tf.alpha(sample(p + x))) - a0, float(tf.alpha(sample(p + y))) - a0, float(tf.alpha(sample(p + z))) - a0);
    }
    return 0.5f * vec3(sample(p + x) - sample(p - x), sample(p + y) - sample(p - y), sample(p + z) - sample(p - z));
  }
  __m256 samples8(__m256 x, __m256 y, __m256 z) const {
    alignas(32) float px[8], py[8], pz[8], v[8];
    _mm256_store_ps(px, x);
    _mm256_store_ps(py, y);
    _mm256_store_ps(pz, z);
    for (int i = 0; i < 8; ++i) v[i] = sample(vec3(px[i], py[i], pz[i]));
    return _mm256_load_ps(v);
  }
};

// Where the samples that decided an answer end: where the ray terminated
// (clearly below the cut: otherwise the whole ray, t1), all of it for MIP,
// whose maximum any sample may change.
float decidedEnd(const std::vector<MediumSegment>& out, size_t before, float t1, float cut, bool mip) {
  if (mip || !(cut > 0.0f) || out.size() <= before) return t1;
  double depth = 0.0;
  for (size_t i = before; i < out.size(); ++i) depth += double(out[i].opticalDepth);
  return std::exp(-depth) < 0.5 * double(cut) ? out.back().tFar : t1;
}

}  // namespace

void VolumeMedium::segments(const PixelRay& ray, float tMin, float tMax, std::vector<MediumSegment>& out) const {
  Ray3 r;
  float t0, t1;
  if (!clip(ray, tMin, tMax, r, t0, t1)) return;
  if (data_.reference) {
    marchReference(ray, r, t0, t1, out);
    return;
  }
  // Paper 003: a pixel whose predicted next change has not come keeps its
  // answer; a cast keeps to the buffer's span (SL2, SL3).
  TemporalBuffer* temporal = ray.primary() && data_.temporal && data_.temporal->active() ? data_.temporal.get() : nullptr;
  if (temporal && temporal->lookup(ray.x, ray.y, ray.alone, tMin, tMax, out)) return;
  // SL3's span adds nothing to empty-space skipping: the cast skips the
  // bricks empty now (those empty from now on among them), and its
  // predictor counts no change of a brick that stays empty.
  const bool skipping = data_.actor.emptySpaceSkipping && data_.emptyBricks;
  const bool spans = temporal && !(skipping && data_.actor.temporalLeaping == TemporalLeaping::Runtime);
  const vec2 span = spans ? temporal->span(ray.x, ray.y, ray.alone, tMin, tMax, r.o, r.d, t0, t1) : vec2(t0, t1);
  const size_t before = out.size();
  const bool mip = data_.actor.mode == VolumeRenderMode::Mip || data_.actor.mode == VolumeRenderMode::Lmip;
  switch (data_.actor.mode) {
    case VolumeRenderMode::Mip:
    case VolumeRenderMode::Lmip: marchMip(ray, r, t0, t1, out); break;  // its span is the whole ray
    case VolumeRenderMode::Dvr:
      if (data_.table) {
        marchDvrTable(ray, r, t0, t1, span, out);
        break;
      }
      [[fallthrough]];
    default: marchDvr(ray, r, t0, t1, span, out); break;
  }
  if (temporal) {
    // The samples that decided the answer: those of the span up to where
    // the ray terminated.
    const float tEnd = decidedEnd(out, before, t1, data_.actor.terminationTransmittance, mip);
    const float from = std::max(t0, span.x), to = std::min(tEnd, span.y);
    const uint32_t until = from <= to ? temporal->nextChangeAlong(r.o, r.d, from, to) : TemporalBuffer::kNever;
    temporal->store(ray.x, ray.y, ray.alone, tMin, tMax, out.data() + before, out.size() - before, until);
    if (batchable() && until != TemporalBuffer::kNever && until < data_.actor.series->series()->frames())
      castAhead(ray, r, t0, t1, until, *temporal);
  }
}

bool VolumeMedium::batchable() const {
  const VolumeActor& a = data_.actor;
  const VolumeSeries* s = a.series ? a.series->series().get() : nullptr;
  return a.temporalBatch && s && (dynamic_cast<const TrleSeries*>(s) || dynamic_cast<const StreamedSeries*>(s)) &&
         a.mode == VolumeRenderMode::Dvr && data_.table && !(data_.gradients && !data_.gradients->filtered.empty()) &&
         !(a.shading && a.shadingGradient == ShadingGradient::Precomputed);
}

void VolumeMedium::castAhead(const PixelRay& ray, const Ray3& r, float t0, float t1, uint32_t from,
                             TemporalBuffer& buffer) const {
  const VolumeActor& a = data_.actor;
  const VolumeSeries& series = *a.series->series();
  const bool shaded = a.shading && hasGradient();
  thread_local std::vector<MediumSegment> answer;
  thread_local std::vector<vec2> interval;
  // As segments() at frame g: the span at g (empty-space skipping's bricks
  // are this frame's, so the span stands in for them: outside it every
  // sample contributes nothing, as in a skipped brick). Its answer stored
  // ahead; the frame of its predicted change returned.
  auto castAt = [&](const auto& volume, uint32_t g) {
    const vec2 span = buffer.spanAt(r.o, r.d, t0, t1, g);
    answer.clear();
    interval.clear();
    const vec2 c(std::max(t0, span.x), std::min(t1, span.y));
    if (c.x < c.y) interval.push_back(c);
    if (!interval.empty()) {
      if (shaded) {
        marchDvrTableShadedOn(volume, ray, r, t0, t1, interval, answer);
      } else {
        IntervalList list{interval};
        marchDvrTableSimdOn<false>(volume, ray, r, t0, t1, list, answer);  // as the frame's own cast
      }
    }
    const float tEnd = decidedEnd(answer, 0, t1, a.terminationTransmittance, false);
    const float lo = std::max(t0, span.x), hi = std::min(tEnd, span.y);
    const uint32_t until = lo <= hi ? buffer.nextChangeAlongAt(r.o, r.d, lo, hi, g) : TemporalBuffer::kNever;
    buffer.storeAhead(ray.x, ray.y, ray.alone, answer.data(), answer.size(), g, until);
    return until;
  };
  const glm::ivec3 dims = series.dims();
  if (const auto* encoded = dynamic_cast<const TrleSeries*>(&series)) {
    for (uint32_t g = from; g < series.frames();)
      g = castAt(SeriesVolume<EncodedVoxels>{{*encoded, g}, dims, vec3(dims - 1), a.shadingGradient, *a.transferFunction}, g);
    return;
  }
  // A store: as far as the window of this span read for the batch.
  const SeriesWindow* window = buffer.window().get();
  if (!window) return;
  for (uint32_t g = from; g < window->end && g > window->from;)
    g = castAt(SeriesVolume<WindowVoxels>{{*window, a.grid->values(), g}, dims, vec3(dims - 1), a.shadingGradient,
                                          *a.transferFunction},
               g);
}

void VolumeMedium::marchIntervals(const Ray3& r, float t0, float t1, const vec2& span, std::vector<vec2>& out) const {
  if (data_.actor.emptySpaceSkipping && data_.emptyBricks)
    nonEmptyIntervals(r, t0, t1, out);
  else
    out.assign(1, vec2(t0, t1));
  if (span.x <= t0 && span.y >= t1) return;
  size_t n = 0;
  for (const vec2& iv : out) {
    const vec2 c(std::max(iv.x, span.x), std::min(iv.y, span.y));
    if (c.x < c.y) out[n++] = c;
  }
  out.resize(n);
}

void VolumeMedium::marchDvr(const PixelRay& ray, const Ray3& r, float t0, float t1, const vec2& span,
                            std::vector<MediumSegment>& out) const {
  const VolumeActor& a = data_.actor;
  const float dt = data_.stepWorld;
  const int steps = std::max(1, int(std::ceil((t1 - t0) / dt)));
  thread_local std::vector<vec2> intervals;
  marchIntervals(r, t0, t1, span, intervals);
  const bool isoLayers = a.mode == VolumeRenderMode::Isosurface || a.mode == VolumeRenderMode::Mixed ||
                         (a.mode == VolumeRenderMode::Bubble && a.bubbleIsosurface);
  const bool volumeTerm = a.mode != VolumeRenderMode::Isosurface;
  const bool bubble = a.mode == VolumeRenderMode::Bubble;
  const bool shaded = a.shading && hasGradient() && !bubble;
  const bool paper = shaded && a.shadingGradient == ShadingGradient::LiveOpacity;
  const float cut = a.terminationTransmittance;
  const vec3& dir = ray.ray.direction;
  const TransferFunction& tf = *a.transferFunction;
  Emitter emit(out, ray.alone);

  int nextStep = 0;  // steps before this were done
  uint64_t taken = 0;
  struct Count {
    const ShardedCounter& total;
    uint64_t& n;
    ~Count() { total.add(n); }
  } count{samples_, taken};
  for (const vec2& iv : intervals) {
    const int kBegin = std::max(nextStep, int(std::floor((iv.x - t0) / dt)));
    const int kEnd = std::min(steps, int(std::ceil((iv.y - t0) / dt)));
    if (kBegin >= kEnd) continue;
    float ta = t0 + float(kBegin) * dt;
    vec3 pa = r.o + ta * r.d;
    float sa = value(pa);
    vec3 ga = shaded || bubble ? gradientAt(pa) : vec3(0.0f);
    taken += uint64_t(kEnd - kBegin + 1);
    for (int k = kBegin; k < kEnd; ++k) {
      const float tb = k + 1 == steps ? t1 : t0 + float(k + 1) * dt;
      const vec3 pb = r.o + tb * r.d;
      const float sb = value(pb);
      const vec3 gb = shaded || bubble ? gradientAt(pb) : vec3(0.0f);
      const float len = tb - ta;

      // Iso crossings inside this step, front to back (front excluded, back included).
      float crossIp[4];
      const Isosurface* crossIso[4];
      int crossings = 0;
      if (isoLayers) {
        const size_t isoCount = bubble ? std::min<size_t>(1, a.isosurfaces.size()) : a.isosurfaces.size();
        for (size_t i = 0; i < isoCount && crossings < 4; ++i) {
          const float v = a.isosurfaces[i].value;
          if ((sa < v && v <= sb) || (sb <= v && v < sa)) {
            crossIp[crossings] = (v - sa) / (sb - sa);
            crossIso[crossings] = &a.isosurfaces[i];
            ++crossings;
          }
        }
        for (int i = 1; i < crossings; ++i)  // insertion sort by depth
          for (int j = i; j > 0 && crossIp[j] < crossIp[j - 1]; --j) {
            std::swap(crossIp[j], crossIp[j - 1]);
            std::swap(crossIso[j], crossIso[j - 1]);
          }
      }

      // The volume part of the step, possibly split at the crossings.
      float from = 0.0f, sFrom = sa;
      for (int c = 0; c <= crossings; ++c) {
        const float to = c < crossings ? crossIp[c] : 1.0f;
        const float sTo = c < crossings ? crossIso[c]->value : sb;
        const float pieceLen = (to - from) * len;
        if (volumeTerm && pieceLen > 0.0f) {
          MediumSegment s;
          s.tNear = ta + from * len;
          s.tFar = c < crossings ? ta + to * len : tb;
          if (bubble) {
            // Opacity kappa * |grad| per voxel step (000, Eq. 4.20), corrected for the step length.
            const float gmag = 0.5f * (glm::length(ga) + glm::length(gb));
            s.opticalDepth = opticalDepthOfAlpha(std::min(bubbleKappa_ * gmag, 1.0f)) * (pieceLen / data_.voxelWorld);
          } else if (data_.table) {
            PreintegratedSample p = data_.table->lookup(sFrom, sTo);
            // Only the last step and split pieces differ from the table's length.
            if (std::abs(pieceLen - dt) > 1e-4f * dt) p = adjustLength(p, dt, pieceLen);
            s.opticalDepth = p.opticalDepth;
            s.radiance = p.color;
          } else {
            const float sigma = float(tf.extinction(sFrom)) / data_.unitDistance;
            s = homogeneousSegment(s.tNear, s.tFar, sigma, sigma * tf.color(sFrom));
          }
          if (!bubble) {
            if (paper) {
              s.radiance *= paperLight(0.5f * (ga + gb), dir);
            } else if (shaded) {
              float spec = 0.0f;
              const vec3 light = lighting(ga + gb, dir, spec);
              s.radiance = s.radiance * light + vec3(spec * -std::expm1(-s.opticalDepth));
            } else {
              s.radiance *= a.emission;
            }
          }
          emit.emit(s);
        }
        if (c < crossings) {
          const float tIso = ta + crossIp[c] * len;
          // In the bubble model the surface is opaque (the combined model of 000, Sec. 4.5).
          emit.emit(isoLayer(*crossIso[c], bubble ? 1.0f : crossIso[c]->opacity, tIso, r.o + tIso * r.d, dir));
          if (bubble) return;  // the combined model: the opaque surface ends the ray
        }
        from = c < crossings ? crossIp[c] : 1.0f;
        sFrom = sTo;
      }
      if (cut > 0.0f && emit.transmittance() < cut) return;  // early ray termination
      ta = tb;
      pa = pb;
      sa = sb;
      ga = gb;
    }
    nextStep = kEnd;
  }
}

// What the unshaded kernel reads in a frame: the actor's grid, or its
// compact copy when it has one (the same values).
struct VolumeMedium::GridVolume {
  const VolumeGrid& grid;
  const CompactVoxels* compact;  // null, or with bytes
  __m256 samples8(__m256 x, __m256 y, __m256 z) const {
    if (!compact) return simd::trilinear(grid, x, y, z);
    if (compact->bytesPerVoxel == 1) return simd::trilinearCompact<1>(*compact, x, y, z);
    return simd::trilinearCompact<2>(*compact, x, y, z);
  }
};

void VolumeMedium::marchDvrTable(const PixelRay& ray, const Ray3& r, float t0, float t1, const vec2& span,
                                 std::vector<MediumSegment>& out) const {
  // Same lattice, lookups and shading as marchDvr (tested equal), with the
  // per-step work reduced to one sample, one table lookup and one exp.
  const VolumeActor& a = data_.actor;
  const float dt = data_.stepWorld;
  const int steps = std::max(1, int(std::ceil((t1 - t0) / dt)));
  const bool shaded = a.shading && hasGradient();
  const bool paper = shaded && a.shadingGradient == ShadingGradient::LiveOpacity;
  const bool regression = data_.gradients && !data_.gradients->filtered.empty();
  if (!regression) {
    marchDvrTableSimd(ray, r, t0, t1, span, shaded, out);
    return;
  }
  thread_local std::vector<vec2> intervals;
  marchIntervals(r, t0, t1, span, intervals);
  const vec3& dir = ray.ray.direction;
  const PreintegrationTable2D& table = *data_.table;
  const bool merge = ray.alone;
  const VolumeGrid& grid = *a.grid;
  auto sampleAt = [&](const vec3& p) { return regression ? value(p) : grid.sample(p); };

  vec3 C(0.0f);
  double depth = 0.0;
  // Early termination once the transmittance exp(-depth) drops below the cut.
  const double cutDepth = cutDepth_;
  float first = -1.0f, last = 0.0f;
  uint64_t taken = 0;
  int nextStep = 0;
  for (const vec2& iv : intervals) {
    const int kBegin = std::max(nextStep, int(std::floor((iv.x - t0) / dt)));
    const int kEnd = std::min(steps, int(std::ceil((iv.y - t0) / dt)));
    if (kBegin >= kEnd) continue;
    float ta = t0 + float(kBegin) * dt;
    float sa = sampleAt(r.o + ta * r.d);
    vec3 ga = shaded ? gradientAt(r.o + ta * r.d) : vec3(0.0f);
    taken += uint64_t(kEnd - kBegin + 1);
    for (int k = kBegin; k < kEnd; ++k) {
      const float tb = k + 1 == steps ? t1 : t0 + float(k + 1) * dt;
      const vec3 pb = r.o + tb * r.d;
      const float sb = sampleAt(pb);
      PreintegratedSample p = table.lookup(sa, sb);
      if (k + 1 == steps && std::abs((tb - ta) - dt) > 1e-4f * dt) p = adjustLength(p, dt, tb - ta);
      vec3 gb(0.0f);
      if (shaded) gb = gradientAt(pb);
      if (p.opticalDepth > 0.0f || p.color != vec3(0.0f)) {
        vec3 radiance;
        if (paper) {
          radiance = p.color * paperLight(0.5f * (ga + gb), dir);
        } else if (shaded) {
          float spec = 0.0f;
          const vec3 light = lighting(ga + gb, dir, spec);
          radiance = p.color * light + vec3(spec * -std::expm1(-p.opticalDepth));
        } else {
          radiance = p.color * a.emission;
        }
        // The transmittance in front of this step is exp(-depth): the exp is
        // off the loop-carried chain (only the sum is), so steps overlap.
        if (merge) {
          if (first < 0.0f) first = ta;
          last = tb;
          C += std::exp(-float(depth)) * radiance;
        } else {
          out.push_back(MediumSegment{ta, tb, p.opticalDepth, radiance});
        }
        depth += p.opticalDepth;
        if (depth > cutDepth) {
          k = kEnd;
          nextStep = steps;
          break;
        }
      }
      ta = tb;
      sa = sb;
      ga = gb;
    }
    if (nextStep == steps) break;
    nextStep = kEnd;
  }
  samples_.add(taken);
  if (merge && first >= 0.0f) out.push_back(MediumSegment{first, last, float(std::min(depth, 1.0e30)), C});
}

// A copy of marchDvrTable's scalar shaded loop over another volume (batch
// rendering reads a series at later frames). The frame's own cast takes
// the chunked kernel (marchDvrTableSimdOn<true>), which gives the same
// bits; the scalar loop above is left for the regression's filtered
// values. Tested equal: the batch test compares every frame with casting
// every pixel, shaded.
template <class Volume>
void VolumeMedium::marchDvrTableShadedOn(const Volume& volume, const PixelRay& ray, const Ray3& r, float t0, float t1,
                                         const std::vector<vec2>& intervals, std::vector<MediumSegment>& out) const {
  const VolumeActor& a = data_.actor;
  const float dt = data_.stepWorld;
  const int steps = std::max(1, int(std::ceil((t1 - t0) / dt)));
  const bool paper = a.shadingGradient == ShadingGradient::LiveOpacity;
  const vec3& dir = ray.ray.direction;
  const PreintegrationTable2D& table = *data_.table;
  const bool merge = ray.alone;
  const Volume local = volume;  // a copy whose members stay in registers across the calls below
  auto sampleAt = [&](const vec3& p) { return local.sample(p); };
  auto gradientAt = [&](const vec3& p) { return local.gradientAt(p); };

  vec3 C(0.0f);
  double depth = 0.0;
  // Early termination once the transmittance exp(-depth) drops below the cut.
  const double cutDepth = cutDepth_;
  float first = -1.0f, last = 0.0f;
  uint64_t taken = 0;
  int nextStep = 0;
  for (const vec2& iv : intervals) {
    const int kBegin = std::max(nextStep, int(std::floor((iv.x - t0) / dt)));
    const int kEnd = std::min(steps, int(std::ceil((iv.y - t0) / dt)));
    if (kBegin >= kEnd) continue;
    float ta = t0 + float(kBegin) * dt;
    float sa = sampleAt(r.o + ta * r.d);
    vec3 ga = gradientAt(r.o + ta * r.d);
    taken += uint64_t(kEnd - kBegin + 1);
    for (int k = kBegin; k < kEnd; ++k) {
      const float tb = k + 1 == steps ? t1 : t0 + float(k + 1) * dt;
      const vec3 pb = r.o + tb * r.d;
      const float sb = sampleAt(pb);
      PreintegratedSample p = table.lookup(sa, sb);
      if (k + 1 == steps && std::abs((tb - ta) - dt) > 1e-4f * dt) p = adjustLength(p, dt, tb - ta);
      const vec3 gb = gradientAt(pb);
      if (p.opticalDepth > 0.0f || p.color != vec3(0.0f)) {
        vec3 radiance;
        if (paper) {
          radiance = p.color * paperLight(0.5f * (ga + gb), dir);
        } else {
          float spec = 0.0f;
          const vec3 light = lighting(ga + gb, dir, spec);
          radiance = p.color * light + vec3(spec * simd::oneMinusExpNegative(p.opticalDepth));
        }
        // The transmittance in front of this step is exp(-depth) (the
        // chunked kernel's: simd::expNegative, std::exp for the paper's
        // model): the exp is off the loop-carried chain (only the sum is),
        // so steps overlap.
        if (merge) {
          if (first < 0.0f) first = ta;
          last = tb;
          C += (paper ? std::exp(-float(depth)) : simd::expNegative(-float(depth))) * radiance;
        } else {
          out.push_back(MediumSegment{ta, tb, p.opticalDepth, radiance});
        }
        depth += p.opticalDepth;
        if (depth > cutDepth) {
          k = kEnd;
          nextStep = steps;
          break;
        }
      }
      ta = tb;
      sa = sb;
      ga = gb;
    }
    if (nextStep == steps) break;
    nextStep = kEnd;
  }
  samples_.add(taken);
  if (merge && first >= 0.0f) out.push_back(MediumSegment{first, last, float(std::min(depth, 1.0e30)), C});
}

void VolumeMedium::marchDvrTableSimd(const PixelRay& ray, const Ray3& r, float t0, float t1, const vec2& span,
                                     bool shaded, std::vector<MediumSegment>& out) const {
  const GridVolume volume{*data_.actor.grid, compact()};
  auto march = [&](auto& intervals) {
    if (shaded)
      marchDvrTableSimdOn<true>(volume, ray, r, t0, t1, intervals, out);
    else
      marchDvrTableSimdOn<false>(volume, ray, r, t0, t1, intervals, out);
  };
  // Skipping over the whole ray: the bricks walked as the march asks for
  // them, so a ray that terminates walks no further.
  if (data_.actor.emptySpaceSkipping && data_.emptyBricks && span.x <= t0 && span.y >= t1) {
    BrickWalk walk(*this, r, t0, t1);
    march(walk);
    bricks_.add(uint64_t(walk.walked));
    return;
  }
  thread_local std::vector<vec2> intervals;
  marchIntervals(r, t0, t1, span, intervals);
  IntervalList list{intervals};
  march(list);
}

template <bool kShaded, class Volume, class Intervals>
void VolumeMedium::marchDvrTableSimdOn(const Volume& volume, const PixelRay& ray, const Ray3& r, float t0, float t1,
                                       Intervals& intervals, std::vector<MediumSegment>& out) const {
  // As marchDvrTable, in chunks of 16 steps, then 32 (a ray that
  // terminates early computes at most a chunk beyond its last composite;
  // measured against 8 growing to 64, 16, 24 to 48 and 32 on vtk-composite
  // and vtk-shaded, 16 then 32 was within 1 % of the best, 5 % faster than
  // 8 to 64): the chunk's lattice samples 8 at a time (simd::samples8),
  // its table lookups with one 16-byte load per corner (the
  // same operations as the scalar lookup, so the same bits; none for a
  // clear step, whose four corners are zero entries, zeroCorner()), in
  // order with the optical depth in front of each contributing step, so
  // that early termination stops at exactly the same step (and the lookups
  // with it), then those steps composited in order, so that sums associate
  // as in the scalar loop. The chunk's last sample is the next chunk's
  // first. Shaded (kShaded): the chunk's contributing steps are lit 8 at a time
  // (lightSteps, the scalar lighting's operations), their points'
  // gradients sampled 8 points at a time from a gradient volume
  // (simd::sampleGradients), else taken when a step first needs them, and
  // composited with the transmittance and opacity of simd::expNegative and
  // oneMinusExpNegative (the paper's model: std::exp, as its scalar loop).
  const VolumeActor& a = data_.actor;
  const PreintegrationTable2D& table = *data_.table;
  const float dt = data_.stepWorld;
  const int steps = std::max(1, int(std::ceil((t1 - t0) / dt)));
  const double cutDepth = cutDepth_;
  const bool merge = ray.alone;
  const float emission = a.emission;

  constexpr int kFirstChunk = 16, kChunk = 32;
  alignas(32) float value[kChunk + 16];
  alignas(32) float tau[kChunk + 8], before[kChunk + 8], transmit[kChunk + 8];
  alignas(32) float w00[kChunk + 8], w01[kChunk + 8], w10[kChunk + 8], w11[kChunk + 8];
  alignas(32) int32_t corner[kChunk + 8];
  alignas(16) float rgba[4 * (kChunk + 8)];
  vec3 gradient[kChunk + 1];  // shaded: the points' gradients, taken when needed
  int gradientPoint[kChunk + 1];  // the lattice point gradient[i] was taken at (-1: none)
  alignas(32) float gsum[3][kChunk + 8], light[3][kChunk + 8], specular[kChunk + 8];  // shaded: the lit steps'
  int lit[kChunk + 8];
  alignas(32) float opacityOf[kChunk + 8];  // shaded: 1 - exp(-tau) of the lit steps
  const bool paper = kShaded && a.shadingGradient == ShadingGradient::LiveOpacity;
  // Shaded by the gradient volume: its samples 8 points at a time.
  const bool precomputed = kShaded && a.shadingGradient == ShadingGradient::Precomputed && data_.gradients;
  int litPoint[2 * kChunk + 8], pointOf[kChunk + 8];  // the lit steps' points, each once, in order
  alignas(32) float pointGradient[3][2 * kChunk + 8];
  const vec3& dir = ray.ray.direction;
  if constexpr (kShaded) std::fill(std::begin(gradientPoint), std::end(gradientPoint), -1);
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 ox = _mm256_set1_ps(r.o.x), oy = _mm256_set1_ps(r.o.y), oz = _mm256_set1_ps(r.o.z);
  const __m256 dx = _mm256_set1_ps(r.d.x), dy = _mm256_set1_ps(r.d.y), dz = _mm256_set1_ps(r.d.z);
  const __m256 vt0 = _mm256_set1_ps(t0), vdt = _mm256_set1_ps(dt);
  // Table lookup constants (as PreintegrationTable2D::lookup).
  const int n = table.resolution();
  const __m256 tmin = _mm256_set1_ps(float(table.params().valueMin));
  const __m256 tinv = _mm256_set1_ps(float(1.0 / ((table.params().valueMax - table.params().valueMin) / double(n - 1))));
  const __m256 tmax = _mm256_set1_ps(float(n - 1));
  const __m256i nm2 = _mm256_set1_epi32(n - 2);
  const float* entries = &table.entry(0, 0).color.r;
  const __m256 one = _mm256_set1_ps(1.0f), zero = _mm256_setzero_ps();
  // A step whose table cells both lie below this index is clear (the
  // table's zeroCorner()): a part of empty-space skipping.
  const __m256i clearBelow = _mm256_set1_epi32(a.emptySpaceSkipping ? table.zeroCorner() : -1);

  __m128 C = _mm_setzero_ps();  // the radiance composited in front (merged), lanes r, g, b
  double depth = 0.0;
  float first = -1.0f, last = 0.0f;
  uint64_t taken = 0, lookups = 0;
  int nextStep = 0;
  int chunk = kFirstChunk;
  int carried = -1;  // the lattice point whose sample value[0] holds from the last chunk (-1: none)
  bool terminated = false;
  for (vec2 iv; intervals.next(iv);) {
    const int kBegin = std::max(nextStep, int(std::floor((iv.x - t0) / dt)));
    const int kEnd = std::min(steps, int(std::ceil((iv.y - t0) / dt)));
    for (int k0 = kBegin; k0 < kEnd && !terminated; k0 += chunk, chunk = std::min(2 * chunk, kChunk)) {
      const int count = std::min(chunk, kEnd - k0);  // steps k0 .. k0 + count - 1, points k0 .. k0 + count
      // Lattice samples, 8 at a time: t = t0 + k dt (the last point of the ray is t1).
      const int from = carried == k0 ? 1 : 0;
      for (int i = from; i <= count; i += 8) {
        const __m256 k = _mm256_add_ps(_mm256_set1_ps(float(k0 + i)), lane);
        __m256 t = _mm256_add_ps(vt0, _mm256_mul_ps(k, vdt));
        if (k0 + i + 8 > steps) {  // lanes at or past the ray's last point
          const __m256 isLast = _mm256_cmp_ps(k, _mm256_set1_ps(float(steps)), _CMP_GE_OQ);
          t = _mm256_blendv_ps(t, _mm256_set1_ps(t1), isLast);
        }
        const __m256 px = _mm256_add_ps(ox, _mm256_mul_ps(t, dx)), py = _mm256_add_ps(oy, _mm256_mul_ps(t, dy)),
                     pz = _mm256_add_ps(oz, _mm256_mul_ps(t, dz));
        _mm256_storeu_ps(value + i, volume.samples8(px, py, pz));
      }
      taken += uint64_t(count + 1 - from);
      // Table indices and weights for the steps (value[i], value[i + 1]), 8 at a time.
      uint32_t clear = 0;  // the steps whose four table corners are all zero (bit i: step i)
      for (int i = 0; i < count; i += 8) {
        const __m256 sf = _mm256_loadu_ps(value + i), sb = _mm256_loadu_ps(value + i + 1);
        const __m256 x = _mm256_min_ps(_mm256_max_ps(_mm256_mul_ps(_mm256_sub_ps(sf, tmin), tinv), zero), tmax);
        const __m256 y = _mm256_min_ps(_mm256_max_ps(_mm256_mul_ps(_mm256_sub_ps(sb, tmin), tinv), zero), tmax);
        const __m256i i0 = _mm256_min_epi32(_mm256_cvttps_epi32(x), nm2), j0 = _mm256_min_epi32(_mm256_cvttps_epi32(y), nm2);
        const __m256 fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(i0)), fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(j0));
        const __m256 gx = _mm256_sub_ps(one, fx), gy = _mm256_sub_ps(one, fy);
        _mm256_store_ps(w00 + i, _mm256_mul_ps(gx, gy));
        _mm256_store_ps(w01 + i, _mm256_mul_ps(gx, fy));
        _mm256_store_ps(w10 + i, _mm256_mul_ps(fx, gy));
        _mm256_store_ps(w11 + i, _mm256_mul_ps(fx, fy));
        _mm256_store_si256(reinterpret_cast<__m256i*>(corner + i),
                           _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(i0, _mm256_set1_epi32(n)), j0), 2));
        const __m256i inClear = _mm256_cmpgt_epi32(clearBelow, _mm256_max_epi32(i0, j0));
        clear |= uint32_t(_mm256_movemask_ps(_mm256_castsi256_ps(inClear))) << i;
      }
      // The steps that are not clear, in order: each one's lookup (the four
      // corners' colour and optical depth as one 16-byte vector each,
      // ((w00 a00 + w01 a01) + w10 a10) + w11 a11), and when it contributes
      // (the others have zero optical depth and colour, so leaving them out
      // changes no sum: x + 0 = x) the optical depth in front of it. The
      // scalar loop terminates at the first step with more than the cut in
      // front of it: the one after the step that crossed it, so the lookups
      // stop there; or at this chunk's first if the last chunk ended past it.
      // A clear step's lookup would be zero: it does not contribute.
      int m = 0, end = count;
      double d = depth;
      uint32_t todo = ~clear & (count == 32 ? ~0u : (1u << count) - 1);
      if (d > cutDepth) todo = 0, end = 0;  // the last chunk ended past the cut
      // The last step of the ray may be shorter than the table's length.
      const int lastLocal = steps - 1 - k0;
      const float tLast = t0 + float(steps - 1) * dt;
      const bool shortLast = lastLocal < count && std::abs((t1 - tLast) - dt) > 1e-4f * dt;
      for (; todo != 0; todo &= todo - 1) {
        const int i = __builtin_ctz(todo);
        ++lookups;
        const float* row0 = entries + corner[i];
        const float* row1 = row0 + 4 * n;
        __m128 s = _mm_add_ps(_mm_mul_ps(_mm_set1_ps(w00[i]), _mm_loadu_ps(row0)),
                              _mm_mul_ps(_mm_set1_ps(w01[i]), _mm_loadu_ps(row0 + 4)));
        s = _mm_add_ps(s, _mm_mul_ps(_mm_set1_ps(w10[i]), _mm_loadu_ps(row1)));
        s = _mm_add_ps(s, _mm_mul_ps(_mm_set1_ps(w11[i]), _mm_loadu_ps(row1 + 4)));
        _mm_store_ps(rgba + 4 * i, s);
        _mm_store_ss(tau + i, _mm_shuffle_ps(s, s, _MM_SHUFFLE(3, 3, 3, 3)));
        // contributes(i) without branches: a colour lane != 0 (NaN too) or !(tau <= 0).
        const int colour = _mm_movemask_ps(_mm_cmp_ps(s, _mm_setzero_ps(), _CMP_NEQ_UQ)) & 7;
        const int opaque = _mm_movemask_ps(_mm_cmp_ps(s, _mm_setzero_ps(), _CMP_NLE_UQ)) & 8;
        bool contributes = (colour | opaque) != 0;
        if (i == lastLocal && shortLast) {
          float* c = rgba + 4 * i;
          const PreintegratedSample p = adjustLength(PreintegratedSample{vec3(c[0], c[1], c[2]), tau[i]}, dt, t1 - tLast);
          c[0] = p.color.r, c[1] = p.color.g, c[2] = p.color.b, tau[i] = p.opticalDepth;
          contributes = !(tau[i] <= 0.0f && c[0] == 0.0f && c[1] == 0.0f && c[2] == 0.0f);
        }
        if (!contributes) continue;
        lit[m] = i;
        before[m++] = float(d);
        d += tau[i];
        if (d > cutDepth) {
          end = std::min(count, i + 1);
          break;
        }
      }
      if constexpr (!kShaded)
        for (int j = 0; j < m; j += 8)
          _mm256_store_ps(transmit + j, simd::expNegative(_mm256_sub_ps(zero, _mm256_load_ps(before + j))));
      // The contributing steps' composites, in order, with the transmittance
      // in front of each (transmit[j] for lit[j]).
      auto tA = [&](int i) { return t0 + float(k0 + i) * dt; };
      auto tB = [&](int i) { return k0 + i + 1 == steps ? t1 : t0 + float(k0 + i + 1) * dt; };
      auto compositeWith = [&](int i, float transmittance, __m128 radiance) {
        if (merge) {
          C = _mm_add_ps(C, _mm_mul_ps(_mm_set1_ps(transmittance), radiance));
        } else {
          alignas(16) float v[4];
          _mm_store_ps(v, radiance);
          out.push_back(MediumSegment{tA(i), tB(i), tau[i], vec3(v[0], v[1], v[2])});
        }
      };
      auto rgb = [&](int i) { return _mm_load_ps(rgba + 4 * i); };  // the 4th lane (optical depth) is not used
      if constexpr (kShaded) {
        // The gradients at a step's two lattice points (slot k mod 65 holds point k).
        auto gradientOf = [&](int point) -> const vec3& {
          const int slot = point % (kChunk + 1);
          if (gradientPoint[slot] != point) {
            const float t = point == steps ? t1 : t0 + float(point) * dt;
            gradient[slot] = gradientAt(r.o + t * r.d);
            gradientPoint[slot] = point;
          }
          return gradient[slot];
        };
        auto toSimd = [](const vec3& v) { return _mm_setr_ps(v.x, v.y, v.z, 0.0f); };
        if (paper) {
          for (int j = 0; j < m; ++j) {
            const int i = lit[j];
            const float* c = rgba + 4 * i;
            const vec3 radiance = vec3(c[0], c[1], c[2]) * paperLight(0.5f * (gradientOf(k0 + i) + gradientOf(k0 + i + 1)), dir);
            compositeWith(i, std::exp(-before[j]), toSimd(radiance));  // as the scalar loop
          }
        } else {
          // The contributing steps' lighting 8 at a time (lightSteps), then their composites in order.
          if (precomputed) {
            // The gradient volume's samples at the steps' points, each point
            // once, 8 at a time (simd::sampleGradients: sampleGradient's bits).
            int np = 0;
            for (int j = 0; j < m; ++j) {
              const int i = lit[j];
              if (np == 0 || litPoint[np - 1] != i) litPoint[np++] = i;
              pointOf[j] = np - 1;  // its points are litPoint[pointOf[j]] and the next
              litPoint[np++] = i + 1;
            }
            for (int q = 0; q < np; q += 8) {
              alignas(32) float t[8];
              for (int l = 0; l < 8; ++l) {
                const int k = k0 + litPoint[std::min(q + l, np - 1)];
                t[l] = k == steps ? t1 : t0 + float(k) * dt;
              }
              const __m256 tv = _mm256_load_ps(t);
              __m256 g[3];
              simd::sampleGradients(*data_.gradients, _mm256_add_ps(ox, _mm256_mul_ps(tv, dx)),
                                    _mm256_add_ps(oy, _mm256_mul_ps(tv, dy)), _mm256_add_ps(oz, _mm256_mul_ps(tv, dz)), g);
              for (int c = 0; c < 3; ++c) _mm256_store_ps(pointGradient[c] + q, g[c]);
            }
            for (int j = 0; j < m; ++j)
              for (int c = 0; c < 3; ++c) gsum[c][j] = pointGradient[c][pointOf[j]] + pointGradient[c][pointOf[j] + 1];
          } else {
            for (int j = 0; j < m; ++j) {
              const int i = lit[j];
              const vec3 g = gradientOf(k0 + i) + gradientOf(k0 + i + 1);
              gsum[0][j] = g.x, gsum[1][j] = g.y, gsum[2][j] = g.z;
            }
          }
          for (int j = m; j < ((m + 7) & ~7); ++j) gsum[0][j] = gsum[1][j] = gsum[2][j] = 0.0f;
          const float* const g3[3] = {gsum[0], gsum[1], gsum[2]};
          float* const l3[3] = {light[0], light[1], light[2]};
          lightSteps(m, g3, dir, l3, specular);
          // The transmittance in front of every lit step and its opacity
          // first, 8 at a time (simd::expNegative, oneMinusExpNegative, as
          // the unshaded composite's transmittance; the scalar loop of
          // marchDvrTableShadedOn takes the same bits).
          for (int j = 0; j < m; ++j) opacityOf[j] = tau[lit[j]];
          for (int j = m; j < ((m + 7) & ~7); ++j) before[j] = opacityOf[j] = 0.0f;
          for (int j = 0; j < m; j += 8) {
            _mm256_store_ps(transmit + j, simd::expNegative(_mm256_sub_ps(zero, _mm256_load_ps(before + j))));
            _mm256_store_ps(opacityOf + j, simd::oneMinusExpNegative(_mm256_load_ps(opacityOf + j)));
          }
          // colour x light + specular x opacity: the scalar loop's vec3
          // expression, lane by lane.
          for (int j = 0; j < m; ++j) {
            const int i = lit[j];
            const __m128 l = _mm_setr_ps(light[0][j], light[1][j], light[2][j], 0.0f);
            compositeWith(i, transmit[j], _mm_add_ps(_mm_mul_ps(rgb(i), l), _mm_set1_ps(specular[j] * opacityOf[j])));
          }
        }
      } else {
        const __m128 e = _mm_set1_ps(emission);
        for (int j = 0; j < m; ++j) compositeWith(lit[j], transmit[j], _mm_mul_ps(rgb(lit[j]), e));
      }
      if (merge)
        for (int j = 0; j < m && first < 0.0f; ++j) first = tA(lit[j]);
      if (merge && m > 0) last = tB(lit[m - 1]);
      depth = d;
      if (end < count) terminated = true;
      value[0] = value[count];  // the next chunk's first point, if it starts here
      carried = k0 + count;
    }
    if (terminated) break;
    nextStep = std::max(nextStep, kEnd);
  }
  samples_.add(taken);
  lookups_.add(lookups);
  if (merge && first >= 0.0f) {
    alignas(16) float c[4];
    _mm_store_ps(c, C);
    out.push_back(MediumSegment{first, last, float(std::min(depth, 1.0e30)), vec3(c[0], c[1], c[2])});
  }
}

void VolumeMedium::marchMip(const PixelRay& ray, const Ray3& r, float t0, float t1,
                            std::vector<MediumSegment>& out) const {
  // Brute force: the maximum (or first local maximum) of the lattice
  // samples. Accelerated, with the same result bit for bit: the intent of
  // 000's interval-coded MIP, to sample only where the maximum can be. The
  // paper codes each voxel's value interval in 2 bits and packs them along
  // the shear axis; for arbitrary perspective rays we keep the maximum of
  // each 4^3-cell brick instead (its value interval, unquantised), visit the
  // ray's block with the highest bound first and then only the blocks whose
  // bound reaches the best sample found (or equals it before the best's
  // depth). LMIP skips, in ray order, the blocks that stay below its
  // threshold. The global maximum's samples are taken 8 at a time (AVX2,
  // from the compact copy when the grid has one).
  const VolumeActor& a = data_.actor;
  const VolumeGrid& grid = *a.grid;
  const float dt = data_.stepWorld;
  const int points = std::max(1, int(std::ceil((t1 - t0) / dt))) + 1;  // lattice points t0 .. t1
  auto tAt = [&](int k) { return k + 1 == points ? t1 : t0 + float(k) * dt; };
  const bool accelerate = a.emptySpaceSkipping && data_.bricks && !data_.bricks->maxAround.empty();  // the MIP's bricks
  float best = -INFINITY, bestT = t0;
  uint64_t taken = 0;
  auto sampleAt = [&](int k) {
    ++taken;
    return grid.sample(r.o + tAt(k) * r.d);
  };

  // The ray's bricks as t-intervals with a bound on their samples: the max
  // over the brick and one voxel around it (BrickGrid::maxAround), which
  // holds for a lattice point that the walk's rounding puts a little past
  // the brick's border. (The max of the brick and its two neighbours on the
  // ray, before: 28 % more samples on vtk-mip.)
  struct Span {
    float t0, t1, bound;
  };
  thread_local std::vector<Span> spans;
  spans.clear();
  if (accelerate) {
    const BrickGrid& b = *data_.bricks;
    const float size = float(data_.bricks->cells);
    glm::ivec3 cell = glm::clamp(glm::ivec3(glm::floor((r.o + t0 * r.d) / size)), glm::ivec3(0), b.count - 1);
    glm::ivec3 step;
    vec3 tNext, tDelta;
    for (int ax = 0; ax < 3; ++ax) {
      step[ax] = r.d[ax] > 0.0f ? 1 : (r.d[ax] < 0.0f ? -1 : 0);
      tNext[ax] = step[ax] > 0 ? (float(cell[ax] + 1) * size - r.o[ax]) / r.d[ax]
                  : step[ax] < 0 ? (float(cell[ax]) * size - r.o[ax]) / r.d[ax] : INFINITY;
      tDelta[ax] = step[ax] != 0 ? size / std::abs(r.d[ax]) : INFINITY;
    }
    float t = t0;
    for (int guard = 0; guard < 100000; ++guard) {
      const Crossing next = nextCrossing(tNext);
      const float tExit = std::min(next.t, t1);
      spans.push_back(Span{t, tExit, b.maxAround[b.index(cell.x, cell.y, cell.z)]});
      if (tExit >= t1) break;
      stepAcross(next.axis, tNext, tDelta, cell, step);
      if (cell[next.axis] < 0 || cell[next.axis] >= b.count[next.axis]) break;
      t = tExit;
    }
    spans.back().t1 = std::max(spans.back().t1, t1);
  }
  // The lattice points with s.t0 <= t < s.t1; the last span's reach the
  // ray's end (every point from k0: the last step may be so short that
  // t0 + k dt rounds to t1 before the last point, which is t1).
  auto pointsIn = [&](const Span& s, int& k0, int& k1) {
    k0 = std::max(0, int(std::ceil((s.t0 - t0) / dt)));
    while (k0 > 0 && tAt(k0 - 1) >= s.t0) --k0;
    while (k0 < points && tAt(k0) < s.t0) ++k0;
    if (s.t1 >= t1) {
      k1 = points;
      return;
    }
    // The first point at or past s.t1: from its estimate, as k0 (the
    // points' t do not decrease with k).
    k1 = std::clamp(int(std::ceil((s.t1 - t0) / dt)), k0, points);
    while (k1 > k0 && tAt(k1 - 1) >= s.t1) --k1;
    while (k1 < points && tAt(k1) < s.t1) ++k1;
  };

  // The lattice points [k0, k1), 8 at a time (the samples of the scalar
  // code bit for bit): the best sample, equal values keeping the first
  // along the ray, as brute force does.
  const GridVolume volume{grid, compact()};
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 vt0 = _mm256_set1_ps(t0), vdt = _mm256_set1_ps(dt), vt1 = _mm256_set1_ps(t1);
  const __m256 vlast = _mm256_set1_ps(float(points - 1));
  auto sampleRange = [&](int k0, int k1) {
    alignas(32) float v[8];
    for (int k = k0; k < k1; k += 8) {
      const __m256 kk = _mm256_add_ps(_mm256_set1_ps(float(k)), lane);
      const __m256 t = _mm256_blendv_ps(_mm256_add_ps(vt0, _mm256_mul_ps(kk, vdt)), vt1,
                                        _mm256_cmp_ps(kk, vlast, _CMP_GE_OQ));  // the last point is t1
      const __m256 x = _mm256_add_ps(_mm256_set1_ps(r.o.x), _mm256_mul_ps(t, _mm256_set1_ps(r.d.x)));
      const __m256 y = _mm256_add_ps(_mm256_set1_ps(r.o.y), _mm256_mul_ps(t, _mm256_set1_ps(r.d.y)));
      const __m256 z = _mm256_add_ps(_mm256_set1_ps(r.o.z), _mm256_mul_ps(t, _mm256_set1_ps(r.d.z)));
      const int n = std::min(8, k1 - k);
      taken += uint64_t(n);
      __m256 s = volume.samples8(x, y, z);
      if (n < 8) s = _mm256_blendv_ps(s, _mm256_set1_ps(-INFINITY), _mm256_cmp_ps(lane, _mm256_set1_ps(float(n)), _CMP_GE_OQ));
      __m128 m = _mm_max_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
      m = _mm_max_ps(m, _mm_movehl_ps(m, m));
      m = _mm_max_ss(m, _mm_movehdup_ps(m));
      const float top = _mm_cvtss_f32(m);
      if (top < best) continue;  // no sample of these reaches the best
      // The first lane holding the vector's maximum is what the scalar loop
      // below ends with: a higher value replaces the best, an equal one
      // comes earlier only if its t is less (the lanes' t do not decrease,
      // but for the ray's last point, t1, which the loop takes).
      const int at = _mm256_movemask_ps(_mm256_cmp_ps(s, _mm256_set1_ps(top), _CMP_EQ_OQ));
      if (at && k + n < points) {
        const float tTop = tAt(k + __builtin_ctz(unsigned(at)));
        if (top > best || tTop < bestT) best = top, bestT = tTop;
        continue;
      }
      _mm256_store_ps(v, s);  // the last point, or a NaN maximum (NaNs never win)
      for (int i = 0; i < n; ++i)
        if (v[i] > best || (v[i] == best && tAt(k + i) < bestT)) best = v[i], bestT = tAt(k + i);
    }
  };
  auto globalMax = [&]() {
    if (!accelerate) {
      sampleRange(0, points);
      return;
    }
    // The block with the highest bound first (a high best early), then the
    // rest in ray order, skipping blocks whose bound is below the best then
    // known; neighbouring blocks that are visited are sampled as one run
    // (fewer, longer runs: faster than deciding block by block, though it
    // samples more; vtk-mip 122 against 154 ms).
    // A block whose bound equals the best matters only before the best's
    // depth (an equal sample there would be the first along the ray).
    size_t first = 0;
    for (size_t i = 1; i < spans.size(); ++i)
      if (spans[i].bound > spans[first].bound) first = i;
    // Where the transfer function is transparent up to a value, a maximum
    // at or below it shows nothing: a ray whose blocks all stay there is
    // done, and such a block cannot hold the maximum of a ray that shows
    // something (that maximum lies above it, in a block bounded above it,
    // as do its equals before it on the ray). What the ray shows is the
    // same bit for bit; only its alpha-zero maxima are not looked for.
    const double clear = a.mode == VolumeRenderMode::Mip ? mipClearUpTo_ : -INFINITY;
    if (double(spans[first].bound) <= clear) return;
    int k0, k1;
    pointsIn(spans[first], k0, k1);
    sampleRange(k0, k1);
    auto wanted = [&](const Span& sp) {
      return double(sp.bound) > clear && (sp.bound > best || (sp.bound == best && sp.t0 < bestT));
    };
    for (size_t i = 0; i < spans.size();) {
      if (i == first || !wanted(spans[i])) {
        ++i;
        continue;
      }
      size_t j = i + 1;
      while (j < spans.size() && j != first && wanted(spans[j])) ++j;
      int runBegin, runEnd, lastBegin, lastEnd;
      pointsIn(spans[i], runBegin, runEnd);
      pointsIn(spans[j - 1], lastBegin, lastEnd);
      sampleRange(runBegin, lastEnd);
      i = j;
    }
  };

  if (a.mode == VolumeRenderMode::Lmip) {
    // The first local maximum above the threshold; rays that never reach it take the global MIP.
    const float thr = a.lmipThreshold;
    bool found = false;
    auto scan = [&](int k0, int k1) {
      for (int k = k0; k < k1; ++k) {
        const float v = sampleAt(k);
        if (v < thr) continue;
        best = v;
        bestT = tAt(k);
        for (++k; k < points; ++k) {  // climb to the local maximum, sampling every point
          const float w = grid.sample(r.o + tAt(k) * r.d);
          ++taken;
          if (w < best) break;
          best = w;
          bestT = tAt(k);
        }
        found = true;
        return;
      }
    };
    if (accelerate) {
      for (const Span& s : spans) {
        if (s.bound < thr) continue;  // this stretch stays below the threshold
        int k0, k1;
        pointsIn(s, k0, k1);
        scan(k0, k1);
        if (found) break;
      }
    } else {
      scan(0, points);
    }
    if (!found) {
      best = -INFINITY;
      globalMax();
    }
  } else {
    globalMax();
  }
  samples_.add(taken);
  const TransferFunction& tf = *a.transferFunction;
  const float alpha = float(tf.alpha(best));
  MediumSegment layer;
  layer.tNear = layer.tFar = bestT;
  layer.opticalDepth = opticalDepthOfAlpha(alpha);
  layer.radiance = alpha * tf.color(best) * a.emission;
  Emitter emit(out, ray.alone);
  emit.emit(layer);
}

void VolumeMedium::marchReference(const PixelRay& ray, const Ray3& r, float t0, float t1,
                                  std::vector<MediumSegment>& out) const {
  // Brute force: 8 sub-steps per lattice step, post-classified at each
  // sub-step's midpoint, integrated in double, no skipping or termination.
  const VolumeActor& a = data_.actor;
  const TransferFunction& tf = *a.transferFunction;
  const double h = double(data_.stepWorld) / 8.0;
  const int n = std::max(1, int(std::ceil((double(t1) - double(t0)) / h)));
  const vec3& dir = ray.ray.direction;
  Emitter emit(out, ray.alone);
  if (a.mode == VolumeRenderMode::Mip || a.mode == VolumeRenderMode::Lmip) {
    float best = -INFINITY, bestT = t0;
    for (int k = 0; k <= n; ++k) {
      const float t = float(std::min(double(t0) + k * h, double(t1)));
      const float v = a.grid->sample(r.o + t * r.d);
      if (v > best) best = v, bestT = t;
      if (a.mode == VolumeRenderMode::Lmip && best >= a.lmipThreshold && v < best) break;
    }
    const float alpha = float(tf.alpha(best));
    emit.emit(MediumSegment{bestT, bestT, opticalDepthOfAlpha(alpha), alpha * tf.color(best) * a.emission});
    return;
  }
  const bool shaded = a.shading && hasGradient();
  double T = 1.0;
  dvec3 L(0.0);
  float previous = value(r.o + t0 * r.d);
  for (int k = 0; k < n; ++k) {
    const double ta = double(t0) + k * h, tb = std::min(double(t0) + (k + 1) * h, double(t1));
    const vec3 pb = r.o + float(tb) * r.d;
    const float sb = value(pb);
    if (a.mode == VolumeRenderMode::Isosurface || a.mode == VolumeRenderMode::Mixed ||
        (a.mode == VolumeRenderMode::Bubble && a.bubbleIsosurface)) {
      for (const Isosurface& iso : a.isosurfaces) {
        if ((previous < iso.value && iso.value <= sb) || (sb <= iso.value && iso.value < previous)) {
          const float ip = (iso.value - previous) / (sb - previous);
          const float t = float(ta + ip * (tb - ta));
          const bool opaque = a.mode == VolumeRenderMode::Bubble;
          const MediumSegment layer = isoLayer(iso, opaque ? 1.0f : iso.opacity, t, r.o + t * r.d, dir);
          if (!ray.alone) {
            emit.emit(layer);
          } else {
            L += T * dvec3(layer.radiance);
            T *= opaque ? 0.0 : std::exp(-double(layer.opticalDepth));
          }
          if (a.mode == VolumeRenderMode::Bubble) k = n;  // ends the ray
          break;
        }
      }
    }
    if (k < n && a.mode != VolumeRenderMode::Isosurface) {
      const vec3 pm = r.o + float(0.5 * (ta + tb)) * r.d;
      const double len = tb - ta;
      double tau = 0.0;
      dvec3 c(0.0);
      if (a.mode == VolumeRenderMode::Bubble) {
        const float gmag = glm::length(gradientAt(pm));
        tau = double(opticalDepthOfAlpha(std::min(bubbleKappa_ * gmag, 1.0f))) * (len / data_.voxelWorld);
      } else {
        const float sm = value(pm);
        const double sigma = tf.extinction(sm) / double(data_.unitDistance);
        dvec3 q = sigma * dvec3(tf.color(sm));
        double specular = 0.0;
        if (shaded) {
          float spec = 0.0f;
          q *= dvec3(lighting(gradientAt(pm), dir, spec));
          specular = spec;
        } else {
          q *= a.emission;
        }
        tau = sigma * len;
        c = q * (len * oneMinusExpOverX(tau)) + specular * -std::expm1(-tau);
      }
      if (!ray.alone) {
        // Shared with other media: fine segments, so the compositor's
        // overlap splitting stays accurate.
        emit.emit(MediumSegment{float(ta), float(tb), float(tau), vec3(c)});
      } else {
        L += T * c;
        T *= std::exp(-tau);
      }
    }
    previous = sb;
  }
  if (T < 1.0 || L != dvec3(0.0)) {
    MediumSegment s;
    s.tNear = t0;
    s.tFar = t1;
    s.opticalDepth = float(std::min(-std::log(std::max(T, 1e-300)), 1e30));
    s.radiance = vec3(L);
    emit.emit(s);  // the ray is this medium's alone: one segment is exact
  }
}

ShadowIdentity VolumeMedium::shadowIdentity() const {
  const VolumeActor& a = data_.actor;
  Hasher h;
  h.add(a.grid->version()).add(a.transferFunction->hash()).add(data_.worldFromIndex).add(a.mode).add(a.classification);
  h.add(data_.stepWorld).add(data_.unitDistance).add(data_.reference).add(a.terminationTransmittance).add(a.bubbleOpacity);
  h.add(a.bubbleIsosurface).add(a.lmipThreshold).add(data_.table.get());
  for (const Isosurface& iso : a.isosurfaces) h.add(iso.value).add(iso.opacity);
  for (const CuttingPlane& c : a.cuttingPlanes) h.add(c.normal).add(c.offset);
  if (a.selectRegion) h.add(a.selectRegion->min).add(a.selectRegion->max);
  return ShadowIdentity{a.grid, h.value | 1};
}

}  // namespace nimbus
