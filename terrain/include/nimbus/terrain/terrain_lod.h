// Continuous level of detail for height fields: Roettger, Heidrich,
// Slusallek and Seidel 1998 (restricted quadtree, d2 roughness, triangle
// fans, geomorphing) as paper 004 Sec. 6 uses it, extended by the ground-fog
// map, whose deviations drive the refinement too.
//
// Quadtree. A node is named by its centre sample (ci, cj) and half size h
// (its edge is 2h cells; the root has h = (N - 1) / 2, the smallest nodes
// h = 1). Every sample is the centre of exactly one node, or the midpoint of
// an edge, or a corner of the root, so per-node data lives at the centre.
//
// Criterion (Roettger's f, with c = accuracy and C = minimum accuracy):
//     f = l / (d * C * max(c * d2, 1)),   refine iff f < 1,
// l = distance from the eye to the node centre (horizontal distance, plus
// the eye's height above the highest (or below the lowest) sample, so that
// l is 1-Lipschitz across nodes), d = edge length in metres, d2 = the
// node's roughness. We use the *saturated* d2: the largest vertical
// deviation of any full-resolution sample inside the node from the node's
// fan (either variant of every fan triangle, split or not), for the terrain
// and the fog-thickness field, over d. So an unrefined node's vertical error
// is at most l / (C c); the module turns a pixel budget into c (see
// pixelAccuracy()).
//
// Propagation. d2 is raised bottom-up, d2(Q) >= K d2(N) for every child N of
// Q and every child of Q's edge neighbours that touches Q, with
// K = (C + sqrt(2.5)) / (2 C) (<= 1 for C >= sqrt(2.5)). Then N refined
// implies Q refined (the distance between their centres is at most
// sqrt(2.5) d), so edge neighbours differ by at most one level and fans
// that include the midpoints of refined neighbours' edges leave no cracks
// and no T-junctions.
//
// Geomorphing. A refined node has the morph weight w = clamp(2 (1 - f), 0, 1)
// (1 without morphing). A node's centre blends from its predictor (the mean
// of the parent's centre and the nearer parent corner, on the parent's fan)
// to its height with its parent's w; an edge midpoint from the mean of the
// edge's ends with the larger w of the two nodes sharing the edge. The
// predictors use the already-morphed values, so at w = 0 the refined mesh
// lies exactly on the coarse one: refinement never pops.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "nimbus/engine/math.h"
#include "nimbus/terrain/height_field.h"

namespace nimbus {

struct TerrainLodParams {
  float accuracy = 100.0f;         // c: larger is finer
  float minimumAccuracy = 8.0f;    // C >= 2: nodes closer than d C always refine
  bool morphing = true;
  bool frustumCulling = true;
};

// Planes dot(n, p) >= d inside, in terrain-local metres.
struct TerrainCulling {
  std::vector<vec4> planes;
  vec3 towardsSun{0.0f, 1.0f, 0.0f};  // shadow casters are kept: boxes are swept away from the sun
};

// One tile of the frame's mesh: a subtree of the quadtree (a node of half
// size `tileHalf`, or a larger leaf) with its own vertices (deduplicated,
// positions relative to `origin`) and triangles.
struct TerrainTile {
  uint32_t node = 0;         // centre sample index j * N + i: unique per node
  vec3 origin{0.0f};         // terrain-local metres of the tile's minimum corner
  std::vector<uint32_t> samples;  // per vertex: the sample index j * N + i
  std::vector<vec3> positions;    // per vertex, relative to origin (morphed heights)
  std::vector<float> fogTop;      // per vertex, fog layer top (morphed) relative to origin; empty without fog
  std::vector<uint32_t> indices;  // three per triangle, counter-clockwise seen from above
  uint64_t digest = 0;            // of positions, fog tops and indices: unchanged tiles keep their BVH
};

// One fog prism: a terrain triangle (terrain-local metres) and the layer's
// thickness above each vertex; prisms come back to front for the eye.
struct FogPrism {
  vec3 bottom[3];
  float thickness[3];
  uint32_t sample[3];  // for the conforming split
};

struct TerrainMesh {
  std::vector<TerrainTile> tiles;
  std::vector<FogPrism> fogPrisms;  // back to front
  size_t triangles() const;
};

class TerrainLod {
 public:
  // `fogThickness` may be null; otherwise it has the terrain's size.
  TerrainLod(std::shared_ptr<const HeightField> terrain, std::shared_ptr<const HeightField> fogThickness,
             float minimumAccuracy);

  const HeightField& terrain() const { return *terrain_; }
  const HeightField* fog() const { return fog_.get(); }
  const std::shared_ptr<const HeightField>& fogField() const { return fog_; }
  const std::shared_ptr<const HeightField>& terrainField() const { return terrain_; }
  // Recomputes the propagation when C changes (cheap compared with the errors).
  void setMinimumAccuracy(float C);
  float minimumAccuracy() const { return C_; }

  // Refinement for an eye in terrain-local metres, every frame, top down.
  void update(const vec3& eye, const TerrainLodParams& params, const TerrainCulling* culling = nullptr);

  // The frame's mesh. Tiles are subtrees of half size `tileHalf` (a power of
  // two) or larger leaves; fog prisms come in a visibility order for `eye`
  // (the quadtree and the fan wedges are a BSP of vertical planes). Meshing
  // into the same `out` frame after frame allocates nothing once the sizes
  // have been reached: `out`'s tiles are refilled in place (their buffers
  // keep their capacity), and the walk's scratch lives in this object (one
  // mesh() at a time).
  void mesh(const vec3& eye, int tileHalf, bool withFog, TerrainMesh& out) const;

  // State of the last update, for tests and counters.
  bool refined(int ci, int cj) const { return weight_[index(ci, cj)] > 0.0f; }
  float morphWeight(int ci, int cj) const { return weight_[index(ci, cj)]; }
  size_t refinedNodes() const { return refinedList_.size(); }
  bool culled(int ci, int cj) const;
  // The frustum test of one node (its box swept away from the sun), asked of
  // every plane: what the refinement decides, which asks only the planes
  // the node's parent straddles. The planes asked in the last update (a
  // node is asked those its parent straddles).
  bool boxOutside(int ci, int cj, int h, const TerrainCulling& culling) const;
  uint64_t planeTests() const { return planeTests_; }
  // The node's propagated roughness d2 and unpropagated vertical error (metres).
  float d2(int ci, int cj) const { return d2_[index(ci, cj)]; }
  float localError(int ci, int cj) const { return error_[index(ci, cj)]; }
  int rootHalf() const { return (terrain_->size() - 1) / 2; }
  // The criterion f of a node for an eye (terrain-local metres).
  float criterion(const vec3& eye, int ci, int cj, int h, const TerrainLodParams& params) const;
  // Memory held by the per-sample arrays (errors, d2, boxes, weights).
  size_t bytes() const;
  // Propagation factor K for minimum accuracy C.
  static float propagationFactor(float C);

  TerrainLod(TerrainLod&&) noexcept;
  ~TerrainLod();

 private:
  size_t index(int i, int j) const { return size_t(j) * size_t(n_) + size_t(i); }
  void computeErrors();
  void propagate();
  // One refinement walk's output: the nodes it refined and culled, and
  // the plane tests it made.
  struct RefineOut {
    std::vector<uint32_t> refined, culled;
    uint64_t planeTests = 0;
    void clear() { refined.clear(), culled.clear(), planeTests = 0; }
  };
  // A subtree left for later: its root and the planes its parent straddles.
  struct RefineTask {
    int ci, cj, h;
    uint32_t planes;
  };
  // `planes`: the culling planes (bits) the parent's box straddles; a plane
  // the box lies wholly inside of is cleared for the children. With
  // `defer`, nodes of half size `deferHalf` are not walked but recorded.
  void refine(int ci, int cj, int h, const vec3& eye, const TerrainLodParams& p, const TerrainCulling* culling,
              uint32_t planes, RefineOut& out, std::vector<RefineTask>* defer, int deferHalf);
  bool boxOutside(int ci, int cj, int h, const TerrainCulling& culling, uint32_t& planes, uint64_t& tests) const;

  std::shared_ptr<const HeightField> terrain_;
  std::shared_ptr<const HeightField> fog_;
  int n_ = 0;
  float C_ = 8.0f;
  float eyeOffsetMax_ = 0.0f, eyeOffsetMin_ = 0.0f;  // highest / lowest sample (fog top included)
  std::vector<float> error_;   // per node centre: saturated vertical deviation, metres
  std::vector<float> d2_;      // per node centre: propagated roughness
  std::vector<float> boxMin_, boxMax_;  // per node centre: height range (fog top included)
  std::vector<float> fogMax_;  // per node centre: largest fog thickness in the node
  std::vector<float> weight_;  // per node centre: morph weight, > 0 iff refined
  std::vector<uint8_t> culled_;
  std::vector<uint32_t> refinedList_, culledList_;
  mutable uint64_t planeTests_ = 0;
  // update()'s walks from frame to frame: the top of the tree, its subtrees
  // (walked in parallel) and what each subtree's walk found.
  RefineOut refineTop_;
  std::vector<RefineTask> refineTasks_;
  std::vector<RefineOut> refineParts_;
  // mesh()'s buffers from frame to frame (terrain_lod.cpp).
  struct MeshScratch;
  mutable std::unique_ptr<MeshScratch> meshScratch_;
};

}  // namespace nimbus
