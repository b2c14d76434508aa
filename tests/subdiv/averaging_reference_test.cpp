// The paper's scheme against a literal, deliberately naive reimplementation of its words
// (sec. 2.2), with its own vertex numbering, maps and sets: "each quad is split into four
// sub-quads with new vertices placed at the midpoints of old edges and at the centroids of
// old faces"; "each crease edge is linearly subdivided into two crease edges"; "for each
// vertex p ... compute the centroids of those quads that contain p. Reposition p at the
// centroid of these centroids"; "each vertex on a crease edge is repositioned at the
// centroid of the midpoints of those crease edges that contain the vertex"; "the
// positions of crease vertices are left unchanged". This covers what OpenSubdiv cannot:
// valence 3 and 5, untagged T-junctions and crease ends.
//
// Only the documented quad order is shared (children of quad q are 4q..4q+3, child i at
// corner i listed first, counter-clockwise), so quads are compared corner by corner.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <map>
#include <set>
#include <string>
#include <utility>

#include "geneatlas/subdiv/hierarchy.h"
#include "support/shapes.h"

namespace geneatlas::subdiv {
namespace {

struct LiteralMesh {
  std::vector<Vec2> points;
  std::vector<std::array<int, 4>> quads;
  std::set<std::pair<int, int>> crease_edges;  // (smaller id, larger id)
  std::set<int> crease_vertices;
};

std::pair<int, int> key(int a, int b) { return {std::min(a, b), std::max(a, b)}; }

LiteralMesh literal(const mesh::QuadMesh& m) {
  LiteralMesh out;
  for (int v = 0; v < m.num_vertices(); ++v) out.points.push_back(m.vertex(v));
  out.quads = m.quads;
  for (const auto& [a, b] : m.crease_edges) out.crease_edges.insert(key(a, b));
  out.crease_vertices.insert(m.crease_vertices.begin(), m.crease_vertices.end());
  return out;
}

LiteralMesh subdivide_literally(const LiteralMesh& m) {
  LiteralMesh out;
  out.points = m.points;
  out.crease_vertices = m.crease_vertices;
  std::map<std::pair<int, int>, int> midpoint;
  auto midpoint_of = [&](int a, int b) {
    auto [it, inserted] = midpoint.try_emplace(key(a, b), static_cast<int>(out.points.size()));
    if (inserted) out.points.push_back((m.points[a] + m.points[b]) / 2);
    return it->second;
  };
  for (const auto& q : m.quads) {
    const int centre = static_cast<int>(out.points.size());
    out.points.push_back((m.points[q[0]] + m.points[q[1]] + m.points[q[2]] + m.points[q[3]]) / 4);
    for (int i = 0; i < 4; ++i)
      out.quads.push_back({q[i], midpoint_of(q[i], q[(i + 1) % 4]), centre, midpoint_of(q[(i + 3) % 4], q[i])});
  }
  for (const auto& [a, b] : m.crease_edges) {
    const int mid = midpoint.at(key(a, b));
    out.crease_edges.insert(key(a, mid));
    out.crease_edges.insert(key(mid, b));
  }

  std::map<int, std::vector<Vec2>> quad_centroids, crease_midpoints;
  for (const auto& q : out.quads) {
    const Vec2 centroid = (out.points[q[0]] + out.points[q[1]] + out.points[q[2]] + out.points[q[3]]) / 4;
    for (int c : q) quad_centroids[c].push_back(centroid);
  }
  for (const auto& [a, b] : out.crease_edges) {
    crease_midpoints[a].push_back((out.points[a] + out.points[b]) / 2);
    crease_midpoints[b].push_back((out.points[a] + out.points[b]) / 2);
  }
  std::vector<Vec2> averaged = out.points;
  for (int p = 0; p < static_cast<int>(out.points.size()); ++p) {
    if (out.crease_vertices.contains(p)) continue;
    const auto& around = crease_midpoints.contains(p) ? crease_midpoints[p] : quad_centroids[p];
    Vec2 sum = Vec2::Zero();
    for (const Vec2& x : around) sum += x;
    averaged[p] = sum / static_cast<double>(around.size());
  }
  out.points = std::move(averaged);
  return out;
}

using test::NamedMesh;

std::vector<NamedMesh> shapes() {
  using namespace test;
  mesh::QuadMesh untagged = jittered(crease_network(), 0.15, 11);
  untagged.crease_vertices.resize(4);  // T-junctions and crease ends left to the averaging rule
  return {
      {"figure4", figure4()},
      {"valence3", jittered(extraordinary(3), 0.05, 12)},
      {"valence5", jittered(extraordinary(5), 0.05, 13)},
      {"valence6", jittered(extraordinary(6), 0.05, 14)},
      {"t_junction", jittered(t_junction(6), 0.15, 15)},
      {"crease_network", jittered(crease_network(), 0.15, 16)},
      {"crease_network_untagged", untagged},
  };
}

TEST(AveragingReference, EqualsALiteralReimplementationOfThePapersRule) {
  for (const auto& [name, m] : shapes()) {
    constexpr int kLevels = 4;
    const Hierarchy hierarchy(m, kLevels);
    LiteralMesh reference = literal(m);
    Positions p = m.vertices;
    for (int k = 1; k <= kLevels; ++k) {
      reference = subdivide_literally(reference);
      p = hierarchy.refine_once(p, k - 1);
      ASSERT_EQ(static_cast<int>(reference.quads.size()), hierarchy.level(k).num_quads()) << name;
      ASSERT_EQ(static_cast<int>(reference.points.size()), hierarchy.level(k).num_vertices) << name;
      double worst = 0;
      for (int q = 0; q < hierarchy.level(k).num_quads(); ++q) {
        const auto corners = hierarchy.quad_corners(p, k, q);
        for (int c = 0; c < 4; ++c)
          worst = std::max(worst, (corners[c] - reference.points[reference.quads[q][c]]).norm());
      }
      EXPECT_LE(worst, 1e-12) << name << " level " << k;
    }
  }
}

// A random affine map x -> A x + t.
struct Affine {
  Eigen::Matrix2d a;
  Eigen::RowVector2d t;
  Positions operator()(const Positions& p) const {
    Positions out = p * a.transpose();
    out.rowwise() += t;
    return out;
  }
};

TEST(AveragingReference, CommutesWithAffineMaps) {
  const Affine affine{(Eigen::Matrix2d() << 1.7, -0.4, 0.9, 0.6).finished(), {120.5, -33.25}};
  for (const auto& [name, m] : shapes()) {
    const Hierarchy hierarchy(m, 5);
    const Positions mapped_first = hierarchy.positions(affine(m.vertices), 5);
    const Positions subdivided_first = affine(hierarchy.positions(m.vertices, 5));
    EXPECT_LE((mapped_first - subdivided_first).cwiseAbs().maxCoeff(), 1e-10) << name;
  }
}

TEST(AveragingReference, ReproducesTheFinerLatticeOfAnAffineGrid) {
  // A grid whose creases run straight along grid lines with their ends tagged is the
  // image of a bilinear parameterisation; subdivision must give the image of the lattice
  // of spacing 2^-k (linear precision), through any affine map.
  const Affine affine{(Eigen::Matrix2d() << 2.0, 0.5, -0.3, 1.5).finished(), {7, 3}};
  const Eigen::Matrix2d inverse = affine.a.inverse();
  for (const mesh::QuadMesh& flat : {test::grid(4, 3), test::single_crease(6, 4, 2), test::t_junction(6),
                                     test::region_touching_boundary(6)}) {
    mesh::QuadMesh m = flat;
    m.vertices = affine(flat.vertices);
    constexpr int k = 4;
    const Hierarchy hierarchy(m, k);
    Positions p = hierarchy.positions(m.vertices, k);
    p.rowwise() -= affine.t;
    p = p * inverse.transpose() * double(1 << k);  // back to lattice units
    std::set<std::pair<long, long>> lattice_points;
    for (int v = 0; v < p.rows(); ++v) {
      EXPECT_NEAR(p(v, 0), std::round(p(v, 0)), 1e-9) << "vertex " << v;
      EXPECT_NEAR(p(v, 1), std::round(p(v, 1)), 1e-9) << "vertex " << v;
      lattice_points.insert({std::lround(p(v, 0)), std::lround(p(v, 1))});
    }
    EXPECT_EQ(static_cast<int>(lattice_points.size()), p.rows()) << "two vertices on one lattice point";
  }
}

}  // namespace
}  // namespace geneatlas::subdiv
