#pragma once
// Exact point location in a level-k quad mesh: which quad contains a point.
//
// Quads may be slightly non-convex (fine levels of a deformed mesh are); the test is a
// crossing-number test on the quad's four edges with a half-open rule, evaluated on each
// edge in a canonical endpoint order. Two quads that share an edge therefore make the same
// decision about it, so a point of a valid mesh (no overlaps) lies in exactly one quad,
// points on shared edges and vertices included; a point on the outer boundary may fall
// outside. Coordinates may be in any frame (atlas µm or pixels) as long as points and
// positions agree.
#include <array>
#include <optional>
#include <vector>

#include "geneatlas/core/geometry.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::subdiv {

// Whether `p` lies inside the quad a b c d (either orientation), by the rule above.
bool quad_contains(const std::array<Vec2, 4>& corners, const Vec2& p);

// Bilinear coordinates (u, v) in [0,1]^2 of `p` in the quad, such that
// p = (1-u)(1-v) c0 + u(1-v) c1 + uv c2 + (1-u)v c3 (Newton iterations from the centre).
// For a point inside the quad the result reproduces p to ~1e-9 of the quad size.
Vec2 bilinear_coordinates(const std::array<Vec2, 4>& corners, const Vec2& p);
Vec2 bilinear_point(const std::array<Vec2, 4>& corners, const Vec2& uv);

// A uniform bucket grid over the mesh's bounding box; every quad is listed in the buckets
// its bounding box overlaps. Building is O(quads), a query tests the few quads of one
// bucket. Holds copies of the corners, not references to the level.
class QuadLocator {
 public:
  // `positions`: level-k vertex positions of `level`. `bucket_size` 0 picks about one
  // average quad bounding box per bucket.
  QuadLocator(const Level& level, const Positions& positions, double bucket_size = 0);

  // The lowest-numbered quad containing p, or -1 when p is outside every quad.
  int locate(const Vec2& p) const;

  int num_quads() const { return static_cast<int>(corners_.size()); }
  const std::array<Vec2, 4>& corners(int quad) const { return corners_.at(quad); }

 private:
  std::vector<std::array<Vec2, 4>> corners_;
  Vec2 origin_ = Vec2::Zero();
  double inverse_bucket_ = 1;
  int columns_ = 1, rows_ = 1;
  std::vector<int> bucket_offsets_;  // bucket b holds bucket_quads_[offsets[b] .. offsets[b+1])
  std::vector<int> bucket_quads_;
};

}  // namespace geneatlas::subdiv
