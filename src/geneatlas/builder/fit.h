#pragma once
// Fitting M0 to a boundary network: the limit crease curves (cubic B-splines whose
// control polygons are the crease chains of M0) are pulled onto the traced boundaries by
// linear least squares through the exact level-k subdivision matrix, then the interior
// vertices are smoothed, which does not move the crease curves.
#include <vector>

#include "geneatlas/builder/boundary.h"
#include "geneatlas/mesh/quad_mesh.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::builder {

struct FitOptions {
  int level = 4;                   // level whose crease points are fitted
  int iterations = 8;              // closest-point rounds
  double smoothing_um = 25;        // sigma of the target boundaries' smoothing
  double smoothness_weight = 0.02; // second differences of the control polygon
  int interior_smoothing_rounds = 30;
};

// Moves the non-corner crease-chain vertices of `m0` (corners stay on the network nodes).
void fit_crease_curves(mesh::QuadMesh& m0, const BoundaryNetwork& network, const FitOptions& options);

// Laplacian smoothing of the vertices on no crease edge; a move that would make an
// incident quad non-convex is not taken.
void smooth_interior(mesh::QuadMesh& m0, int rounds);

// Level-0 quads that are, or have a descendant that is, inverted or degenerate at some
// level 0..max_level
// (empty when the mesh stays valid).
// Spreads the smooth neighbours of each given crease vertex evenly over the angle of their
// sector (between the crease edges around it), which is what the subdivision rules of a
// crease vertex expect; used to repair quads that invert below level 0.
void even_out_corner_fans(mesh::QuadMesh& m0, const std::vector<int>& corners);

// The level-0 quads that cross themselves (mesh::is_simple_quad), overlap another
// (mesh::overlapping_quads) or whose descendants invert (area <= 0) at some level up to
// max_level. `hierarchy` is built from m0's
// topology to at least max_level; `level0` are positions.
std::vector<int> bad_quads_below(const subdiv::Hierarchy& hierarchy, const Positions& level0, int max_level);

}  // namespace geneatlas::builder
