#pragma once
// The two terms of the paper's energy E^k = E_f^k + E_d^k (sec. 3.2) on a level-k mesh.
#include <vector>

#include "geneatlas/core/geometry.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::fit {

// ---- Deformation term (eq. 2) -------------------------------------------------------
//
// Every level-k quad (c0 c1 c2 c3) is split into triangles (c0 c1 c2) and (c0 c2 c3).
// For every pair of edge-adjacent triangles (p1 p2 p3) and (p2 p3 p4) sharing edge p2 p3
// (across the diagonal inside a quad, and across every interior mesh edge) one row of D
// holds the coefficients of eq. 2 with signed areas a_ijk of the undeformed mesh,
//   (a_423 p1 + a_143 p2 + a_124 p3 - a_123 p4) / A^2,   A = |a_123| + |a_234|,
// which is the area-weighted residual a_123 (T(p4) - p4') of the affine map T fixed by
// the first three points, so D P' = 0 whenever P' is an affine image of P.
// D is rows x level.num_vertices; it applies to both coordinates alike.
SparseMatrix deformation_operator(const subdiv::Level& level, const Positions& undeformed);

// E_d^k = 4^-k * sum over rows r of |(D P')_r|^2, with P' level-k positions.
double deformation_energy(const SparseMatrix& deformation, const Positions& deformed, int k);

// ---- Fit term (eq. 1) ---------------------------------------------------------------

// Mesh vertices that can be matched to image points, with the neighbours along their
// curve that define their normal: normal_i = perp(P[next_i] - P[prev_i]).
struct CurveVertices {
  std::vector<int> ids, prev, next;
  int size() const { return static_cast<int>(ids.size()); }
};

// Every vertex of closed loops (such as outline_loops), its neighbours cyclic.
CurveVertices loop_vertices(const std::vector<std::vector<int>>& loops);

// Unit normals of the curve vertices at level-k positions P: the right-hand perpendicular
// of the chord prev -> next (in a y-up frame), times `sign`. With curves that have the
// brain on their left, sign = +1 gives outward normals for an orientation-preserving
// frame and sign = -1 after a map with negative determinant (such as the y flip into
// pixels). Rows are zero where the chord is degenerate.
Positions curve_normals(const CurveVertices& vertices, const Positions& level_positions, double sign);

struct MatchOptions {
  double max_angle_degrees = 45;  // normal cone
  double max_distance = 0;        // search radius, in the points' units
  bool either_sign = false;       // normals match up to sign (internal edges)
};

struct Correspondence {
  int point = 0;   // row of the data points
  int vertex = 0;  // index into CurveVertices
  double weight = 0;  // cos(2 * angle between the normals)
};

// For every data point b_j with unit normal n_j, the closest curve vertex whose normal
// is within the cone and which lies within max_distance; w_j = cos(2 angle). Points with
// no such vertex are left out. max_distance must be positive (the vertices are bucketed
// in cells that wide: grid_index.h).
std::vector<Correspondence> match_points(const Positions& points, const Positions& normals,
                                         const Positions& vertex_positions, const Positions& vertex_normals,
                                         const MatchOptions& options);

// Signed distances n_j . (b_j - p_j) of the matches, in the points' units.
std::vector<double> normal_residuals(const std::vector<Correspondence>& matches, const Positions& points,
                                     const Positions& normals, const Positions& vertex_positions);

// The matches whose |residual| is at most max(min_distance, factor * median |residual|):
// data points with no counterpart on the mesh (the cut edge of a missing piece, the
// sides of a tear, debris stuck to the tissue) lie far from the mesh once the rest fits,
// while true correspondences shrink together. factor <= 0 keeps every match.
std::vector<Correspondence> reject_outliers(const std::vector<Correspondence>& matches, const Positions& points,
                                            const Positions& normals, const Positions& vertex_positions,
                                            double factor, double min_distance);

// E_f = sum_j w_j (n_j . (b_j - p_j))^2 with p_j = vertex_positions[vertex_j].
double fit_energy(const std::vector<Correspondence>& matches, const Positions& points,
                  const Positions& normals, const Positions& vertex_positions);

// The same energy as a quadratic in the vertex positions: per curve vertex v a 2x2 block
// M_v = sum w n n^T and g_v = sum w (n . b) n, and c = sum w (n . b)^2, so that
// E_f = sum_v p_v^T M_v p_v - 2 g_v . p_v + c.
struct FitQuadratic {
  std::vector<Eigen::Matrix2d> blocks;
  std::vector<Vec2> linear;
  double constant = 0;
  double total_weight = 0;
};
FitQuadratic fit_quadratic(const std::vector<Correspondence>& matches, const Positions& points,
                           const Positions& normals, int num_vertices);
double evaluate(const FitQuadratic& quadratic, const Positions& vertex_positions);

}  // namespace geneatlas::fit
