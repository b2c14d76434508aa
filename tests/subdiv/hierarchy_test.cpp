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

TEST(Hierarchy, RejectsOutOfRangeLevel) {
  const Hierarchy h(test::grid(2, 2), 2);
  EXPECT_THROW(h.positions(test::grid(2, 2).vertices, 3), Error);
}

}  // namespace
}  // namespace geneatlas::subdiv
