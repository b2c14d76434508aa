#pragma once
// The crease-curve network of an atlas: maximal chains of level-0 crease edges between
// crease vertices (or vertices where the number of crease edges is not two), and their
// level-k polylines with unit normals.
//
// Orientation: along a curve's direction the quads of `left_region` lie on the left and
// those of `right_region` on the right (-1 = outside the mesh). Curves on the outer
// boundary run with the brain on their left; internal curves run with
// left_region < right_region. Normals are the right-hand perpendiculars of the tangent,
// so they point into right_region: on the outer boundary, out of the brain.
#include <cstdint>
#include <vector>

#include "geneatlas/core/geometry.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::subdiv {

struct CreaseCurve {
  std::vector<int> edges;              // level-0 edge ids in order along the curve
  std::vector<std::uint8_t> reversed;  // 1 when edge runs from edges[e][1] to edges[e][0]
  bool closed = false;
  int left_region = -1;
  int right_region = -1;

  bool on_outer_boundary() const { return right_region < 0; }
};

std::vector<CreaseCurve> extract_crease_curves(const Hierarchy& hierarchy);

// Level-k vertex ids along the curve, first to last. A closed curve does not repeat its
// first vertex.
std::vector<int> curve_vertex_ids(const Hierarchy& hierarchy, const CreaseCurve& curve, int k);

struct CurvePolyline {
  std::vector<int> vertex_ids;  // level-k vertex ids
  Positions points;             // their positions
  Positions normals;            // unit normals pointing into right_region
  bool closed = false;
  int left_region = -1;
  int right_region = -1;
};

// Polylines of every curve at level k, from level-k positions.
std::vector<CurvePolyline> crease_polylines(const Hierarchy& hierarchy,
                                            const std::vector<CreaseCurve>& curves,
                                            const Positions& level_k, int k);

}  // namespace geneatlas::subdiv
