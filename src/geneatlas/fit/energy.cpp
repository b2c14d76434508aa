#include "geneatlas/fit/energy.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "geneatlas/core/error.h"
#include "geneatlas/fit/grid_index.h"

namespace geneatlas::fit {

namespace {

double signed_area(const Vec2& a, const Vec2& b, const Vec2& c) { return 0.5 * cross(a, b, c); }

}  // namespace

SparseMatrix deformation_operator(const subdiv::Level& level, const Positions& undeformed) {
  GENEATLAS_ASSERT(undeformed.rows() == level.num_vertices, "positions do not match the level");
  std::vector<Eigen::Triplet<double>> triplets;
  int row = 0;
  auto add_pair = [&](int p1, int p2, int p3, int p4) {
    const Vec2 x1 = undeformed.row(p1).transpose(), x2 = undeformed.row(p2).transpose();
    const Vec2 x3 = undeformed.row(p3).transpose(), x4 = undeformed.row(p4).transpose();
    const double a123 = signed_area(x1, x2, x3);
    const double quad_area = std::abs(a123) + std::abs(signed_area(x2, x4, x3));
    if (!(quad_area > 0)) return;
    const double norm = 1.0 / (quad_area * quad_area);
    triplets.emplace_back(row, p1, signed_area(x4, x2, x3) * norm);
    triplets.emplace_back(row, p2, signed_area(x1, x4, x3) * norm);
    triplets.emplace_back(row, p3, signed_area(x1, x2, x4) * norm);
    triplets.emplace_back(row, p4, -a123 * norm);
    ++row;
  };
  // The triangle of quad q that holds its edge i, by the vertex opposite that edge:
  // (c0 c1 c2) holds edges 0 and 1, (c0 c2 c3) edges 2 and 3.
  auto opposite = [&](int q, int i) { return level.quads[q][(i == 0 || i == 3) ? 2 : 0]; };
  std::vector<std::array<int, 2>> edge_sides(level.num_edges(), {-1, -1});  // q * 4 + i
  for (int q = 0; q < level.num_quads(); ++q) {
    const mesh::Quad& c = level.quads[q];
    add_pair(c[1], c[0], c[2], c[3]);  // across the diagonal c0 c2
    for (int i = 0; i < 4; ++i) {
      auto& sides = edge_sides[level.quad_edges[q][i]];
      sides[sides[0] < 0 ? 0 : 1] = 4 * q + i;
    }
  }
  for (int e = 0; e < level.num_edges(); ++e) {
    const auto [first, second] = edge_sides[e];
    if (second < 0) continue;  // boundary edge
    const int q = first / 4, i = first % 4;
    add_pair(opposite(q, i), level.quads[q][i], level.quads[q][(i + 1) % 4], opposite(second / 4, second % 4));
  }
  SparseMatrix d(row, level.num_vertices);
  d.setFromTriplets(triplets.begin(), triplets.end());
  return d;
}

double deformation_energy(const SparseMatrix& deformation, const Positions& deformed, int k) {
  const Eigen::MatrixXd residual = deformation * deformed;
  return std::pow(4.0, -k) * residual.squaredNorm();
}

CurveVertices loop_vertices(const std::vector<std::vector<int>>& loops) {
  CurveVertices out;
  for (const std::vector<int>& loop : loops) {
    const int n = static_cast<int>(loop.size());
    for (int i = 0; i < n; ++i) {
      out.ids.push_back(loop[i]);
      out.prev.push_back(loop[(i + n - 1) % n]);
      out.next.push_back(loop[(i + 1) % n]);
    }
  }
  return out;
}

Positions curve_normals(const CurveVertices& vertices, const Positions& level_positions, double sign) {
  Positions normals(vertices.size(), 2);
  for (int i = 0; i < vertices.size(); ++i) {
    const Eigen::RowVector2d chord = level_positions.row(vertices.next[i]) - level_positions.row(vertices.prev[i]);
    const double length = chord.norm();
    normals.row(i) = length > 0 ? Eigen::RowVector2d(chord.y(), -chord.x()) * (sign / length)
                                : Eigen::RowVector2d(0, 0);
  }
  return normals;
}

std::vector<Correspondence> match_points(const Positions& points, const Positions& normals,
                                         const Positions& vertex_positions, const Positions& vertex_normals,
                                         const MatchOptions& options) {
  GENEATLAS_ASSERT(points.rows() == normals.rows(), "points and normals differ in number");
  GENEATLAS_ASSERT(options.max_distance > 0, "a match needs a positive search radius");
  std::vector<Correspondence> matches;
  if (vertex_positions.rows() == 0) return matches;
  const double min_cos = std::cos(options.max_angle_degrees * M_PI / 180);
  const double max_distance2 = options.max_distance * options.max_distance;
  // Cells as wide as the search radius: every vertex within it of a point lies in the
  // 3 x 3 cells around the point's.
  const Box bounds{vertex_positions.colwise().minCoeff().transpose(), vertex_positions.colwise().maxCoeff().transpose()};
  const GridIndex grid(point_boxes(vertex_positions), bounds, options.max_distance);
  matches.reserve(points.rows());
  for (Eigen::Index j = 0; j < points.rows(); ++j) {
    const double bx = points(j, 0), by = points(j, 1), nx = normals(j, 0), ny = normals(j, 1);
    double best = max_distance2;
    int best_vertex = -1;
    double best_cos = 0;
    // The nearest vertex in the cone; of equally near ones the last (what a scan in
    // vertex order keeps).
    const auto consider = [&](std::uint32_t index) {
      const auto v = static_cast<Eigen::Index>(index);
      const double dx = vertex_positions(v, 0) - bx, dy = vertex_positions(v, 1) - by;
      const double d2 = dx * dx + dy * dy;
      if (d2 > best || (d2 == best && v <= best_vertex)) return;
      double c = nx * vertex_normals(v, 0) + ny * vertex_normals(v, 1);
      if (options.either_sign) c = std::abs(c);
      if (c < min_cos) return;
      best = d2, best_vertex = static_cast<int>(v), best_cos = c;
    };
    const int cx = grid.column(bx), cy = grid.row(by);
    grid.visit_ring(cx, cy, 0, consider);
    grid.visit_ring(cx, cy, 1, consider);
    if (best_vertex >= 0)
      matches.push_back({static_cast<int>(j), best_vertex, 2 * best_cos * best_cos - 1});
  }
  return matches;
}

std::vector<double> normal_residuals(const std::vector<Correspondence>& matches, const Positions& points,
                                     const Positions& normals, const Positions& vertex_positions) {
  std::vector<double> out;
  out.reserve(matches.size());
  for (const Correspondence& m : matches)
    out.push_back(normals.row(m.point).dot(points.row(m.point) - vertex_positions.row(m.vertex)));
  return out;
}

std::vector<Correspondence> reject_outliers(const std::vector<Correspondence>& matches, const Positions& points,
                                            const Positions& normals, const Positions& vertex_positions,
                                            double factor, double min_distance) {
  if (factor <= 0 || matches.empty()) return matches;
  const std::vector<double> residuals = normal_residuals(matches, points, normals, vertex_positions);
  std::vector<double> sizes(residuals.size());
  for (std::size_t i = 0; i < residuals.size(); ++i) sizes[i] = std::abs(residuals[i]);
  const auto middle = sizes.begin() + static_cast<std::ptrdiff_t>(sizes.size() / 2);
  std::nth_element(sizes.begin(), middle, sizes.end());
  const double limit = std::max(min_distance, factor * *middle);
  std::vector<Correspondence> kept;
  kept.reserve(matches.size());
  for (std::size_t i = 0; i < matches.size(); ++i)
    if (std::abs(residuals[i]) <= limit) kept.push_back(matches[i]);
  return kept;
}

double fit_energy(const std::vector<Correspondence>& matches, const Positions& points,
                  const Positions& normals, const Positions& vertex_positions) {
  double energy = 0;
  const std::vector<double> residuals = normal_residuals(matches, points, normals, vertex_positions);
  for (std::size_t i = 0; i < matches.size(); ++i) energy += matches[i].weight * residuals[i] * residuals[i];
  return energy;
}

FitQuadratic fit_quadratic(const std::vector<Correspondence>& matches, const Positions& points,
                           const Positions& normals, int num_vertices) {
  FitQuadratic q;
  q.blocks.assign(num_vertices, Eigen::Matrix2d::Zero());
  q.linear.assign(num_vertices, Vec2::Zero());
  for (const Correspondence& m : matches) {
    const Vec2 n = normals.row(m.point).transpose();
    const double offset = n.dot(points.row(m.point).transpose());
    q.blocks[m.vertex] += m.weight * n * n.transpose();
    q.linear[m.vertex] += m.weight * offset * n;
    q.constant += m.weight * offset * offset;
    q.total_weight += m.weight;
  }
  return q;
}

double evaluate(const FitQuadratic& quadratic, const Positions& vertex_positions) {
  double energy = quadratic.constant;
  for (std::size_t v = 0; v < quadratic.blocks.size(); ++v) {
    const Vec2 p = vertex_positions.row(static_cast<Eigen::Index>(v)).transpose();
    energy += p.dot(quadratic.blocks[v] * p) - 2 * quadratic.linear[v].dot(p);
  }
  return energy;
}

}  // namespace geneatlas::fit
