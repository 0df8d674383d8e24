// View-dependent C-LOD of a cloud field (paper 004, Secs. 2-3).
//
// A forest of octrees over the CloudField lattice. Per node (level l >= 1,
// 2^l cells per edge): the local error D, the maximum over its 19
// non-corner points (12 edge, 6 face, 1 centre) and both fields (each
// normalised by its maximum) of |value - predictor|, with the predictors
// of the tetrahedra: edge = mean of its ends, face = mean of the two
// corners on the face's diagonal, centre = mean of the central
// tetrahedron's 4 corners (so D = 0 exactly where the coarse tetrahedra
// reproduce the data). D is propagated bottom-up, D = max(D, K_max D_child)
// with K_max = C / (2C - sqrt(3)/2) (Eqs. 2-5), and stored 16-bit quantised,
// rounded up so that the propagation survives quantisation.
//
// Per frame (update): top-down from the roots, e = s C max(c D, 1) / d
// (Eq. 1; s node size and d eye-to-centre distance, in cells) and
// e' = clamp(e - 1, 0, 1) (Eq. 6); a node is refined when e > 1.
//
// Morphing (Sec. 3, with Eq. 8's weights the right way round): a refined
// node's non-corner vertex takes S' = (1 - w) predictor + w S, w the least
// e' of the same-level nodes sharing it (0 for one not refined this frame;
// nodes outside the lattice are left out). Predictors use the morphed
// corner values, so the recursion runs top-down. A vertex shared with an
// unrefined neighbour gets w = 0, i.e. the value of the neighbour's
// tetrahedra there: the T-vertex substitution of Sec. 2.3, at any level
// difference.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "nimbus/clouds/cloud_field.h"

namespace nimbus {

struct CloudLodParams {
  float accuracy = 100.0f;       // c: larger is finer
  float minimumAccuracy = 2.0f;  // C >= 1: d < s C always refines
  bool morphing = true;          // off: refined vertices take their true values at once
};

// One leaf of the current mesh: a node (or unit cell) with its 8 corners'
// morphed density and light values; 5 tetrahedra by its parity.
struct CloudLeaf {
  glm::ivec3 min{0};  // lattice point of its lowest corner
  int level = 0;      // 2^level cells per edge
  int parity = 0;
  float f[8], g[8];   // corners c = x + 2y + 4z
};

// A frame's mesh: the leaves (back to front for the eye it was made for)
// and the refined nodes above them, flattened for ray traversal.
struct CloudMesh {
  struct Node {
    glm::ivec3 min{0};
    int level = 0;
    int32_t child[8];  // node indices, -1 for culled children
    int32_t leaf = -1; // >= 0: this node is a leaf (index into leaves)
  };
  std::vector<CloudLeaf> leaves;
  std::vector<Node> nodes;
  std::vector<int32_t> roots;  // node indices of the roots kept
  size_t tetrahedra() const { return leaves.size() * 5; }
};

class CloudLod {
 public:
  explicit CloudLod(std::shared_ptr<const CloudField> field, float minimumAccuracy = 2.0f);

  // Recomputes D (after the field or its lighting changed).
  void computeErrors(float minimumAccuracy);

  // The refinement pass for an eye in index space (cells). Recomputes the
  // errors first when params.minimumAccuracy differs from theirs (K_max
  // depends on C).
  void update(const vec3& eye, const CloudLodParams& params);
  // Eq. 1 for one node: e = s C max(c D, 1) / d with the stored D.
  float refinementValue(int level, const glm::ivec3& node, const vec3& eye, const CloudLodParams& params) const;

  // Frustum in index space: planes (n, d) with dot(n, p) >= d inside; empty
  // for none. `zeroDensity`: density at or below which a leaf is culled by
  // the zero-opacity test (a leaf is culled only when all 8 corners are).
  CloudMesh mesh(const vec3& eye, const std::vector<vec4>& frustum, float zeroDensity) const;

  int levels() const { return levels_; }
  glm::ivec3 nodeCount(int level) const;
  float error(int level, const glm::ivec3& node) const;  // D as stored (dequantised)
  float localError(int level, const glm::ivec3& node) const;  // before propagation (for tests)
  bool refined(int level, const glm::ivec3& node) const;
  float morphFactor(int level, const glm::ivec3& node) const;  // e' this frame, 0 if not reached
  size_t refinedNodes() const { return refinedThisFrame_; }
  float kMax() const { return kMax_; }
  const CloudField& field() const { return *field_; }

  // The current mesh's morphed density at an index-space point (tests).
  float evaluate(const vec3& p, bool light = false) const;

 private:
  size_t slot(int level, const glm::ivec3& n) const;
  bool inDomain(int level, const glm::ivec3& n) const;
  void visitUpdate(int level, const glm::ivec3& n, const vec3& eye, const CloudLodParams& params);
  // Morphed values of the 27 points of refined node n from its corners (3x3x3, x fastest).
  void morphNode(int level, const glm::ivec3& n, const float cornersF[8], const float cornersG[8], float outF[27],
                 float outG[27]) const;
  float sharerWeight(int level, const glm::ivec3& n, const glm::ivec3& point) const;

  std::shared_ptr<const CloudField> field_;
  int levels_ = 0;
  std::vector<size_t> levelOffset_;   // per level: start of its nodes in the arrays
  std::vector<glm::ivec3> levelCount_;
  std::vector<uint16_t> errorQ_;      // quantised D
  std::vector<float> localError_;
  float errorScale_ = 1.0f;           // D = q * scale
  std::vector<float> morph_;          // e'
  std::vector<uint32_t> stamp_;       // frame that wrote morph_
  uint32_t frame_ = 0;
  float kMax_ = 0.0f;
  float errorsMinimumAccuracy_ = 0.0f;  // the C the errors were propagated with
  size_t refinedThisFrame_ = 0;
};

}  // namespace nimbus
