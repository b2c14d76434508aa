// Crease curves (src/geneatlas/subdiv/curves.h): B-spline limit, independence of the
// vertices off the crease network, affine invariance, orientation and normal conventions,
// and the separation of regions (the paper's figure 4 and the named edge-case shapes).
#include "geneatlas/subdiv/curves.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <string>

#include "support/shapes.h"

namespace geneatlas::subdiv {
namespace {

using test::NamedMesh;

// The named shapes; figure 4 as in the paper, with its two T-junctions left to the
// averaging rule.
std::vector<NamedMesh> shapes() {
  using namespace test;
  // Without its one crease vertex the island is a closed curve.
  mesh::QuadMesh closed_island = jittered(crease_network(), 0.15, 28);
  std::erase(closed_island.crease_vertices, grid_vertex(20, 12, 3));
  return {
      {"figure4", jittered(figure4(), 0.05, 21)},
      {"single_crease", jittered(single_crease(6, 5, 2), 0.15, 22)},
      {"t_junction", jittered(t_junction(6), 0.15, 23)},
      {"valence3", jittered(extraordinary(3), 0.05, 24)},
      {"valence5", jittered(extraordinary(5), 0.05, 25)},
      {"region_touching_boundary", jittered(region_touching_boundary(6), 0.15, 26)},
      {"crease_network", jittered(crease_network(), 0.15, 27)},
      {"closed_island", closed_island},
  };
}

// Uniform cubic B-spline of `control` (rows) at parameter u in [0, m] (m = number of spans).
// An open polygon is extended by the phantom points 2 P0 - P1 and 2 Pm - Pm-1, the end
// condition under which the spline interpolates its ends; a closed one is periodic.
Eigen::RowVector2d bspline(const Positions& control, bool closed, double u) {
  const int n = static_cast<int>(control.rows());
  const int spans = closed ? n : n - 1;
  auto point = [&](int i) -> Eigen::RowVector2d {
    if (closed) return control.row(((i % n) + n) % n);
    if (i < 0) return 2 * control.row(0) - control.row(1);
    if (i > n - 1) return 2 * control.row(n - 1) - control.row(n - 2);
    return control.row(i);
  };
  const int s = std::min(static_cast<int>(std::floor(u)), spans - 1);
  const double t = u - s, t2 = t * t, t3 = t2 * t;
  return ((1 - t) * (1 - t) * (1 - t) * point(s - 1) + (3 * t3 - 6 * t2 + 4) * point(s) +
          (-3 * t3 + 3 * t2 + 3 * t + 1) * point(s + 1) + t3 * point(s + 2)) /
         6.0;
}

double size_of(const Positions& p) { return (p.colwise().maxCoeff() - p.colwise().minCoeff()).norm(); }

TEST(CreaseCurves, ConvergeToTheCubicBSplineOfTheirControlPolygonAndInterpolateCreaseVertices) {
  // A curve is a B-spline between crease vertices; an untagged junction (figure 4's
  // T-junctions) moves, so there every junction is tagged.
  for (const auto& [name, untagged] : shapes()) {
    const mesh::QuadMesh m = test::with_crease_junctions_tagged(untagged);
    const int max_level = name == "crease_network" ? 6 : 5;
    int closed_curves = 0;
    const Hierarchy hierarchy(m, max_level);
    const auto curves = extract_crease_curves(hierarchy);
    const auto control = crease_polylines(hierarchy, curves, m.vertices, 0);
    std::set<int> crease_vertices(m.crease_vertices.begin(), m.crease_vertices.end());
    std::vector<double> previous_error(curves.size(), 0);
    Positions p = m.vertices;
    for (int k = 0; k <= max_level; ++k) {
      if (k > 0) p = hierarchy.refine_once(p, k - 1);
      const auto lines = crease_polylines(hierarchy, curves, p, k);
      for (std::size_t c = 0; c < curves.size(); ++c) {
        const Positions& q = lines[c].points;
        const Positions& polygon = control[c].points;
        const int n = static_cast<int>(q.rows());
        const bool closed = curves[c].closed;
        closed_curves += closed && k == 0;
        const double scale = 1.0 / (1 << k);
        const std::string where = fmt::format("{} curve {} level {}", name, c, k);
        if (!closed) {
          ASSERT_TRUE(crease_vertices.contains(lines[c].vertex_ids.front())) << where;
          ASSERT_TRUE(crease_vertices.contains(lines[c].vertex_ids.back())) << where;
          EXPECT_EQ(q.row(0), polygon.row(0)) << where;
          EXPECT_EQ(q.row(n - 1), polygon.row(polygon.rows() - 1)) << where;
        }
        // The limit point of B-spline control point t, (Q[t-1] + 4 Q[t] + Q[t+1]) / 6 with
        // the same end condition, is exactly the level-0 spline at t / 2^k.
        double limit_error = 0, error = 0;
        for (int t = 0; t < n; ++t) {
          const Eigen::RowVector2d prev = closed ? q.row((t + n - 1) % n)
                                          : t > 0 ? Eigen::RowVector2d(q.row(t - 1))
                                                  : Eigen::RowVector2d(2 * q.row(0) - q.row(1));
          const Eigen::RowVector2d next = closed ? q.row((t + 1) % n)
                                          : t < n - 1 ? Eigen::RowVector2d(q.row(t + 1))
                                                      : Eigen::RowVector2d(2 * q.row(n - 1) - q.row(n - 2));
          const Eigen::RowVector2d exact = bspline(polygon, closed, t * scale);
          limit_error = std::max(limit_error, ((prev + 4 * q.row(t) + next) / 6 - exact).norm());
          error = std::max(error, (q.row(t) - exact).norm());
        }
        EXPECT_LE(limit_error, 1e-12 * size_of(m.vertices)) << where;
        // Control points approach the curve by a factor 4 per level.
        if (k >= 2 && previous_error[c] > 1e-9) {
          EXPECT_LE(error, 0.3 * previous_error[c]) << where;
        }
        if (k == max_level) {
          EXPECT_LE(error, 2e-3) << where;
        }
        previous_error[c] = error;
      }
    }
    EXPECT_EQ(closed_curves, name == "closed_island" ? 1 : 0) << name;
  }
}

// Positions of every curve polyline at level k, concatenated.
Positions curve_points(const Hierarchy& h, const std::vector<CreaseCurve>& curves, const Positions& p0, int k) {
  const auto lines = crease_polylines(h, curves, h.positions(p0, k), k);
  int rows = 0;
  for (const auto& line : lines) rows += static_cast<int>(line.points.rows());
  Positions all(rows, 2);
  rows = 0;
  for (const auto& line : lines) {
    all.middleRows(rows, line.points.rows()) = line.points;
    rows += static_cast<int>(line.points.rows());
  }
  return all;
}

std::vector<std::uint8_t> on_crease_edge(const Level& level) {
  std::vector<std::uint8_t> on(level.num_vertices, 0);
  for (int e = 0; e < level.num_edges(); ++e)
    if (level.edge_is_crease[e]) on[level.edges[e][0]] = on[level.edges[e][1]] = 1;
  return on;
}

TEST(CreaseCurves, DoNotMoveWhenAVertexOffTheCreaseNetworkMoves) {
  for (const auto& [name, m] : shapes()) {
    constexpr int k = 4;
    const Hierarchy hierarchy(m, k);
    const auto curves = extract_crease_curves(hierarchy);
    const Positions reference = curve_points(hierarchy, curves, m.vertices, k);
    const auto on_crease = on_crease_edge(hierarchy.level(0));
    int moved = 0;
    for (int v = 0; v < m.num_vertices(); ++v) {
      mesh::QuadMesh changed = m;
      changed.vertices.row(v) += Eigen::RowVector2d(0.21, -0.17);
      const Positions points = curve_points(hierarchy, curves, changed.vertices, k);
      if (on_crease[v]) {
        EXPECT_GT((points - reference).cwiseAbs().maxCoeff(), 1e-3) << name << " crease vertex " << v;
      } else {
        EXPECT_TRUE(points == reference) << name << ": moving vertex " << v << " moved a crease curve";
        ++moved;
      }
    }
    if (name == "crease_network") {
      EXPECT_GT(moved, 100);
    }
  }
}

TEST(CreaseCurves, SubdivisionMatrixRowsOfCurveVerticesOnlyWeighCreaseVertices) {
  const mesh::QuadMesh m = test::crease_network();
  const Hierarchy hierarchy(m, 4);
  const SparseMatrix s = hierarchy.subdivision_matrix(4);
  const auto on_crease = on_crease_edge(hierarchy.level(0));
  for (const auto& line : crease_polylines(hierarchy, extract_crease_curves(hierarchy),
                                           hierarchy.positions(m.vertices, 4), 4))
    for (int v : line.vertex_ids)
      for (SparseMatrix::InnerIterator it(s, v); it; ++it)
        EXPECT_TRUE(on_crease[it.col()]) << "row " << v << " weighs vertex " << it.col();
}

TEST(CreaseCurves, CommuteWithAffineMapsAndNormalsRotateWithSimilarities) {
  const double angle = 0.7, scale = 2.5;
  Eigen::Matrix2d rotation;
  rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  const Eigen::Matrix2d general = (Eigen::Matrix2d() << 1.3, 0.4, -0.2, 0.8).finished();
  const Eigen::RowVector2d shift(-40, 12.5);
  for (const auto& [name, m] : shapes()) {
    constexpr int k = 3;
    const Hierarchy hierarchy(m, k);
    const auto curves = extract_crease_curves(hierarchy);
    const auto lines = crease_polylines(hierarchy, curves, hierarchy.positions(m.vertices, k), k);
    const Eigen::Matrix2d similarity = scale * rotation;
    for (const Eigen::Matrix2d& a : {similarity, general}) {
      Positions mapped = m.vertices * a.transpose();
      mapped.rowwise() += shift;
      const auto mapped_lines = crease_polylines(hierarchy, curves, hierarchy.positions(mapped, k), k);
      for (std::size_t c = 0; c < lines.size(); ++c) {
        Positions expected = lines[c].points * a.transpose();
        expected.rowwise() += shift;
        EXPECT_LE((mapped_lines[c].points - expected).cwiseAbs().maxCoeff(), 1e-10) << name;
        if (a == similarity) {
          EXPECT_LE((mapped_lines[c].normals - lines[c].normals * rotation.transpose()).cwiseAbs().maxCoeff(),
                    1e-10)
              << name;
        }
      }
    }
  }
}

// Level-k quads by directed edge: a counter-clockwise quad traverses each of its edges with
// its interior on the left.
std::map<std::pair<int, int>, int> quads_by_directed_edge(const Level& level) {
  std::map<std::pair<int, int>, int> by_edge;
  for (int q = 0; q < level.num_quads(); ++q)
    for (int i = 0; i < 4; ++i) by_edge[{level.quads[q][i], level.quads[q][(i + 1) % 4]}] = q;
  return by_edge;
}

Eigen::RowVector2d centroid(const Level& level, const Positions& p, int q) {
  const auto& quad = level.quads[q];
  return (p.row(quad[0]) + p.row(quad[1]) + p.row(quad[2]) + p.row(quad[3])) / 4;
}

TEST(CreaseCurves, FollowTheDocumentedOrientationAndNormalsPointIntoTheRightRegion) {
  for (const auto& [name, m] : shapes()) {
    const Hierarchy hierarchy(m, 4);
    const auto curves = extract_crease_curves(hierarchy);
    for (const CreaseCurve& curve : curves) {
      if (curve.on_outer_boundary()) {
        EXPECT_GE(curve.left_region, 0) << name;
      } else {
        // left == right for a crease inside one region (crease_network's open crease).
        EXPECT_LE(curve.left_region, curve.right_region) << name << ": internal curves run with left < right";
        EXPECT_GE(curve.left_region, 0) << name;
      }
    }
    for (int k = 0; k <= 4; ++k) {
      const Level& level = hierarchy.level(k);
      const Positions p = hierarchy.positions(m.vertices, k);
      const auto by_edge = quads_by_directed_edge(level);
      std::set<std::pair<int, int>> covered;
      for (const CurvePolyline& line : crease_polylines(hierarchy, curves, p, k)) {
        const int n = static_cast<int>(line.vertex_ids.size());
        const int spans = line.closed ? n : n - 1;
        if (line.closed) {
          EXPECT_NE(line.vertex_ids.front(), line.vertex_ids.back()) << name;
        }
        for (int i = 0; i < n; ++i) EXPECT_NEAR(line.normals.row(i).norm(), 1.0, 1e-12) << name;
        for (int i = 0; i < spans; ++i) {
          const int a = line.vertex_ids[i], b = line.vertex_ids[(i + 1) % n];
          const std::string where = fmt::format("{} level {} curve edge ({}, {})", name, k, a, b);
          EXPECT_TRUE(covered.insert({std::min(a, b), std::max(a, b)}).second) << where << " twice";
          const auto left = by_edge.find({a, b}), right = by_edge.find({b, a});
          ASSERT_NE(left, by_edge.end()) << where << ": no quad on the left";
          EXPECT_EQ(level.quad_regions[left->second], line.left_region) << where;
          if (line.right_region < 0) {
            EXPECT_EQ(right, by_edge.end()) << where << ": a boundary curve has a quad on its right";
          } else {
            ASSERT_NE(right, by_edge.end()) << where;
            EXPECT_EQ(level.quad_regions[right->second], line.right_region) << where;
          }
          // Normals at both ends of the edge point to its right, so into the right region
          // and out of the mesh on the outer boundary; from level 3 on, where corners are
          // smoothed away, also away from the left quad's centroid and toward the right's.
          const Eigen::RowVector2d direction = line.points.row((i + 1) % n) - line.points.row(i);
          const Eigen::RowVector2d to_the_right(direction.y(), -direction.x());
          for (int end : {i, (i + 1) % n}) {
            EXPECT_GT(line.normals.row(end).dot(to_the_right), 0) << where;
            if (k < 3) continue;
            EXPECT_LT(line.normals.row(end).dot(centroid(level, p, left->second) - line.points.row(end)), 0)
                << where;
            if (right != by_edge.end()) {
              EXPECT_GT(line.normals.row(end).dot(centroid(level, p, right->second) - line.points.row(end)), 0)
                  << where;
            }
          }
        }
      }
      int crease_edges = 0;
      for (int e = 0; e < level.num_edges(); ++e) crease_edges += level.edge_is_crease[e];
      EXPECT_EQ(static_cast<int>(covered.size()), crease_edges) << name << ": polylines do not cover the creases";
    }
  }
}

// Connected components of quads across non-crease edges.
std::vector<int> components_across_smooth_edges(const Level& level) {
  std::vector<std::vector<int>> edge_quads(level.num_edges());
  for (int q = 0; q < level.num_quads(); ++q)
    for (int e : level.quad_edges[q]) edge_quads[e].push_back(q);
  std::vector<int> component(level.num_quads(), -1);
  int count = 0;
  for (int start = 0; start < level.num_quads(); ++start) {
    if (component[start] >= 0) continue;
    std::vector<int> stack{start};
    component[start] = count;
    while (!stack.empty()) {
      const int q = stack.back();
      stack.pop_back();
      for (int e : level.quad_edges[q])
        if (!level.edge_is_crease[e])
          for (int other : edge_quads[e])
            if (component[other] < 0) {
              component[other] = count;
              stack.push_back(other);
            }
    }
    ++count;
  }
  return component;
}

// The crease network separates the regions at level k: no smooth path of quads joins two
// regions, every quad keeps its level-0 ancestor's region, and every quad stays
// counter-clockwise (no fold-over).
void expect_regions_separated(const std::string& name, const mesh::QuadMesh& m, int max_level) {
  const Hierarchy hierarchy(m, max_level);
  Positions p = m.vertices;
  for (int k = 0; k <= max_level; ++k) {
    if (k > 0) p = hierarchy.refine_once(p, k - 1);
    const Level& level = hierarchy.level(k);
    const std::vector<int> component = components_across_smooth_edges(level);
    std::map<int, int> component_region;
    for (int q = 0; q < level.num_quads(); ++q) {
      EXPECT_EQ(level.quad_regions[q], m.quad_regions[q >> (2 * k)]) << name;
      const auto [it, inserted] = component_region.try_emplace(component[q], level.quad_regions[q]);
      EXPECT_EQ(it->second, level.quad_regions[q]) << name << " level " << k << ": regions leak at quad " << q;
      const auto c = hierarchy.quad_corners(p, k, q);
      EXPECT_GT(signed_quad_area(c[0], c[1], c[2], c[3]), 0) << name << " level " << k << " quad " << q;
    }
  }
}

TEST(CreaseCurves, Figure4SeparatesItsTwoRegionsAtEveryLevel) {
  const mesh::QuadMesh m = test::figure4();
  ASSERT_EQ(m.num_quads(), 3);
  ASSERT_EQ(m.crease_edges.size(), 8u);
  ASSERT_EQ(m.crease_vertices.size(), 1u);
  expect_regions_separated("figure4", m, 6);
  const Hierarchy hierarchy(m, 0);
  int internal = 0;
  for (const auto& curve : extract_crease_curves(hierarchy))
    if (!curve.on_outer_boundary()) {
      ++internal;
      EXPECT_EQ(curve.left_region, 0);
      EXPECT_EQ(curve.right_region, 1);
    }
  EXPECT_EQ(internal, 2);  // the two crease edges from the crease vertex to the boundary
}

TEST(CreaseCurves, NamedShapesKeepTheirRegionsSeparated) {
  for (const auto& [name, m] : shapes()) expect_regions_separated(name, m, 4);
}

TEST(CreaseCurves, RegionCheckDetectsAMissingCrease) {
  // Without its crease, single_crease's two regions touch across smooth edges.
  mesh::QuadMesh m = test::single_crease(4, 3, 2);
  m.crease_edges.resize(m.crease_edges.size() - 3);
  const Hierarchy hierarchy(m, 1);
  const std::vector<int> component = components_across_smooth_edges(hierarchy.level(1));
  EXPECT_EQ(*std::max_element(component.begin(), component.end()), 0);
}

}  // namespace
}  // namespace geneatlas::subdiv
