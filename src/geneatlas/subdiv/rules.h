#pragma once
// The pure rules of the paper's creased Catmull-Clark scheme (sec. 2.2), apart from any
// topology. One round = bilinear subdivision, then centroid averaging:
//   bilinear:  new vertices at edge midpoints and quad centroids; old ones stay.
//   averaging: a vertex on no crease edge  -> centroid of the centroids of its quads;
//              a vertex on crease edges    -> centroid of the midpoints of its crease edges;
//              a crease vertex             -> stays where it is.
// On a crease chain the averaging step is p/2 + (a + b)/4, i.e. Lane-Riesenfeld cubic
// B-spline subdivision, which is why crease curves converge to cubic B-splines.
#include <cstdint>

#include "geneatlas/core/geometry.h"

namespace geneatlas::subdiv {

enum class VertexRule : std::uint8_t {
  kSmooth,  // on no crease edge: centroid of quad centroids
  kCrease,  // on at least one crease edge, not a crease vertex: centroid of crease-edge midpoints
  kCorner,  // a crease vertex: fixed
};

constexpr VertexRule vertex_rule(bool is_crease_vertex, int crease_edge_count) {
  if (is_crease_vertex) return VertexRule::kCorner;
  return crease_edge_count > 0 ? VertexRule::kCrease : VertexRule::kSmooth;
}

inline Vec2 edge_point(const Vec2& a, const Vec2& b) { return 0.5 * (a + b); }

inline Vec2 face_point(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  return 0.25 * (a + b + c + d);
}

}  // namespace geneatlas::subdiv
