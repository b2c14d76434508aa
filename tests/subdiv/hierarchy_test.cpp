#include "geneatlas/subdiv/hierarchy.h"

#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "support/shapes.h"

namespace geneatlas::subdiv {
namespace {

TEST(Hierarchy, QuadTreeOrderAndRegionInheritance) {
  const mesh::QuadMesh m = test::figure4();
  const Hierarchy h(m, 4);
  for (int k = 1; k <= 4; ++k) {
    const Level& level = h.level(k);
    ASSERT_EQ(level.num_quads(), m.num_quads() << (2 * k));
    for (int q = 0; q < level.num_quads(); ++q)
      EXPECT_EQ(level.quad_regions[q], m.quad_regions[q >> (2 * k)]) << "level " << k << " quad " << q;
  }
}

TEST(Hierarchy, MatrixRowsSumToOneAndReproducePositions) {
  const mesh::QuadMesh m = test::t_junction(6);
  const Hierarchy h(m, 4);
  for (int k = 0; k <= 4; ++k) {
    const SparseMatrix s = h.subdivision_matrix(k);
    ASSERT_EQ(s.rows(), h.level(k).num_vertices);
    const Eigen::VectorXd sums = s * Eigen::VectorXd::Ones(s.cols());
    EXPECT_LT((sums.array() - 1.0).abs().maxCoeff(), 1e-12) << "level " << k;
    const Positions direct = h.positions(m.vertices, k);
    const Positions via_matrix = s * m.vertices;
    EXPECT_LT((direct - via_matrix).cwiseAbs().maxCoeff(), 1e-12) << "level " << k;
  }
}

TEST(Hierarchy, CreaseVerticesStayFixed) {
  const mesh::QuadMesh m = test::figure4();
  const Hierarchy h(m, 5);
  const Positions p = h.positions(m.vertices, 5);
  for (int v : m.crease_vertices) EXPECT_EQ(p.row(v), m.vertices.row(v));
}

TEST(Hierarchy, NumbersChildrenAsDocumented) {
  // hierarchy.h: old vertices keep their ids, then one midpoint per edge, then one centroid
  // per quad; child 4f+i = (v_i, m_i, c, m_{i-1}); edges 2e, 2e+1 are the halves of e from
  // its first vertex, then 2ne + 4f + i joins m_i to c.
  const Hierarchy h(test::t_junction(4), 3);
  for (int j = 0; j < 3; ++j) {
    const Level& parent = h.level(j);
    const Level& child = h.level(j + 1);
    const int nv = parent.num_vertices, ne = parent.num_edges();
    ASSERT_EQ(child.num_vertices, nv + ne + parent.num_quads());
    ASSERT_EQ(child.num_edges(), 2 * ne + 4 * parent.num_quads());
    for (int e = 0; e < ne; ++e) {
      EXPECT_EQ(child.edges[2 * e], (mesh::EdgePair{parent.edges[e][0], nv + e}));
      EXPECT_EQ(child.edges[2 * e + 1], (mesh::EdgePair{nv + e, parent.edges[e][1]}));
      EXPECT_EQ(child.edge_is_crease[2 * e], parent.edge_is_crease[e]);
      EXPECT_EQ(child.edge_is_crease[2 * e + 1], parent.edge_is_crease[e]);
    }
    for (int f = 0; f < parent.num_quads(); ++f)
      for (int i = 0; i < 4; ++i) {
        const int centroid = nv + ne + f;
        const int m_i = nv + parent.quad_edges[f][i], m_prev = nv + parent.quad_edges[f][(i + 3) % 4];
        EXPECT_EQ(child.quads[4 * f + i], (mesh::Quad{parent.quads[f][i], m_i, centroid, m_prev}));
        EXPECT_EQ(child.edges[2 * ne + 4 * f + i], (mesh::EdgePair{m_i, centroid}));
        EXPECT_FALSE(child.edge_is_crease[2 * ne + 4 * f + i]);
        for (int c = 0; c < 4; ++c) {  // quad_edges[q][c] joins corners c and c+1
          const auto [a, b] = child.edges[child.quad_edges[4 * f + i][c]];
          const int from = child.quads[4 * f + i][c], to = child.quads[4 * f + i][(c + 1) % 4];
          EXPECT_TRUE((a == from && b == to) || (a == to && b == from));
        }
      }
  }
  // Level-k descendants of level-0 edge e are edges e * 2^k + t, a chain from its first vertex.
  const Level& level0 = h.level(0);
  const Level& level3 = h.level(3);
  for (int e = 0; e < level0.num_edges(); ++e) {
    int at = level0.edges[e][0];
    for (int t = 0; t < 8; ++t) {
      EXPECT_EQ(level3.edges[e * 8 + t][0], at);
      at = level3.edges[e * 8 + t][1];
    }
    EXPECT_EQ(at, level0.edges[e][1]);
  }
}

TEST(Hierarchy, LevelsZeroToSixOnTwoHundredQuads) {
  const mesh::QuadMesh m = test::jittered(test::crease_network(), 0.15, 31);
  const Hierarchy h(m, 6);
  const Level& level6 = h.level(6);
  ASSERT_EQ(level6.num_quads(), 200 << 12);
  const Positions p = h.positions(m.vertices, 6);
  ASSERT_EQ(p.rows(), level6.num_vertices);
  EXPECT_TRUE(p.allFinite());
  for (int q = 0; q < level6.num_quads(); ++q) {
    const auto c = h.quad_corners(p, 6, q);
    ASSERT_GT(signed_quad_area(c[0], c[1], c[2], c[3]), 0) << "quad " << q << " folded over";
  }
  const SparseMatrix s = h.subdivision_matrix(6);
  const Eigen::VectorXd sums = s * Eigen::VectorXd::Ones(s.cols());
  EXPECT_LT((sums.array() - 1.0).abs().maxCoeff(), 1e-12);
  EXPECT_LT((Positions(s * m.vertices) - p).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(Hierarchy, RejectsOutOfRangeLevel) {
  const Hierarchy h(test::grid(2, 2), 2);
  EXPECT_THROW(h.positions(test::grid(2, 2).vertices, 3), Error);
}

}  // namespace
}  // namespace geneatlas::subdiv
