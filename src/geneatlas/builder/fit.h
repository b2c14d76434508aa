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
// `hierarchy` is built from m0's topology to at least max_level; `level0` are positions.
std::vector<int> quads_inverted_below(const subdiv::Hierarchy& hierarchy, const Positions& level0, int max_level);

}  // namespace geneatlas::builder
