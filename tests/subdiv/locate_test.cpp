#include "geneatlas/subdiv/locate.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "support/shapes.h"

namespace geneatlas::subdiv {
namespace {

// Reference: every quad that contains p, by testing all of them.
std::vector<int> brute_force(const Hierarchy& h, const Positions& p, int k, const Vec2& point) {
  std::vector<int> hits;
  for (int q = 0; q < h.level(k).num_quads(); ++q)
    if (quad_contains(h.quad_corners(p, k, q), point)) hits.push_back(q);
  return hits;
}

// A smooth, orientation-preserving but non-affine bend of the plane, so fine quads become
// slightly non-convex and edges are not axis-aligned.
Positions bend(const Positions& p) {
  Positions out = p;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    out(i, 0) += 0.25 * std::sin(1.3 * p(i, 1));
    out(i, 1) += 0.2 * std::sin(0.9 * p(i, 0) + 0.5);
  }
  return out;
}

TEST(QuadContains, UnitSquareInsideOutsideAndEdges) {
  const std::array<Vec2, 4> square{Vec2(0, 0), Vec2(1, 0), Vec2(1, 1), Vec2(0, 1)};
  EXPECT_TRUE(quad_contains(square, Vec2(0.5, 0.5)));
  EXPECT_FALSE(quad_contains(square, Vec2(1.5, 0.5)));
  EXPECT_FALSE(quad_contains(square, Vec2(0.5, -1e-12)));
  // Half-open rule: the left and bottom edges are in, the right and top edges are out.
  EXPECT_TRUE(quad_contains(square, Vec2(0.0, 0.5)));
  EXPECT_FALSE(quad_contains(square, Vec2(1.0, 0.5)));
  EXPECT_TRUE(quad_contains(square, Vec2(0.5, 0.0)));
  EXPECT_FALSE(quad_contains(square, Vec2(0.5, 1.0)));
}

TEST(QuadContains, NonConvexQuad) {
  // A dart: corner 2 pushed inside, so the quad is non-convex at corner 2.
  const std::array<Vec2, 4> dart{Vec2(0, 0), Vec2(2, 0), Vec2(0.8, 0.8), Vec2(0, 2)};
  EXPECT_TRUE(quad_contains(dart, Vec2(0.5, 0.5)));
  EXPECT_FALSE(quad_contains(dart, Vec2(1.2, 1.2)));  // in the convex hull, not in the dart
  EXPECT_TRUE(quad_contains(dart, Vec2(1.5, 0.2)));
}

TEST(QuadLocator, GridPointsOnSharedEdgesAndVerticesBelongToExactlyOneQuad) {
  const Hierarchy h(test::grid(4, 3), 2);
  const Positions p = h.positions(test::grid(4, 3).vertices, 2);
  const QuadLocator locator(h.level(2), p);
  // Level-2 vertices of a unit grid sit on a 1/4 lattice; test every lattice and half-lattice
  // point strictly inside the grid.
  for (int i = 1; i < 32; ++i)
    for (int j = 1; j < 24; ++j) {
      const Vec2 point(i / 8.0, j / 8.0);
      const std::vector<int> hits = brute_force(h, p, 2, point);
      ASSERT_EQ(hits.size(), 1u) << "point " << point.transpose();
      EXPECT_EQ(locator.locate(point), hits[0]);
    }
  EXPECT_EQ(locator.locate(Vec2(-0.1, 1)), -1);
  EXPECT_EQ(locator.locate(Vec2(2, 3.5)), -1);
}

TEST(QuadLocator, AgreesWithBruteForceOnBentSubdividedMeshes) {
  std::mt19937_64 engine(7);
  for (const auto& m0 : {test::t_junction(4), test::extraordinary(5), test::single_crease(5, 3, 2)}) {
    const Hierarchy h(m0, 3);
    const Positions p = h.positions(bend(m0.vertices), 3);
    const QuadLocator locator(h.level(3), p);
    const Vec2 lo = p.colwise().minCoeff().transpose(), hi = p.colwise().maxCoeff().transpose();
    int inside = 0;
    for (int trial = 0; trial < 3000; ++trial) {
      const double u = (engine() >> 11) * 0x1.0p-53, v = (engine() >> 11) * 0x1.0p-53;
      const Vec2 point = lo + Vec2(u * (hi.x() - lo.x()), v * (hi.y() - lo.y()));
      const std::vector<int> hits = brute_force(h, p, 3, point);
      ASSERT_LE(hits.size(), 1u) << "overlapping quads at " << point.transpose();
      EXPECT_EQ(locator.locate(point), hits.empty() ? -1 : hits[0]);
      inside += !hits.empty();
    }
    EXPECT_GT(inside, 1000);  // the sample really exercised the inside
    // Vertices of the fine mesh (shared by up to valence-many quads): one quad each when
    // interior. Check the located quad has the vertex as a corner.
    for (int v = 0; v < h.level(3).num_vertices; ++v) {
      const Vec2 point = p.row(v).transpose();
      const int q = locator.locate(point);
      const std::vector<int> hits = brute_force(h, p, 3, point);
      ASSERT_LE(hits.size(), 1u);
      EXPECT_EQ(q, hits.empty() ? -1 : hits[0]);
      if (q >= 0) {
        const auto& quad = h.level(3).quads[q];
        EXPECT_NE(std::find(quad.begin(), quad.end(), v), quad.end());
      }
    }
  }
}

TEST(BilinearCoordinates, InvertsBilinearPoint) {
  const std::array<Vec2, 4> quad{Vec2(0, 0), Vec2(3, 0.4), Vec2(2.5, 2), Vec2(-0.2, 1.5)};
  for (double u : {0.0, 0.2, 0.7, 1.0})
    for (double v : {0.0, 0.3, 0.9}) {
      const Vec2 uv = bilinear_coordinates(quad, bilinear_point(quad, Vec2(u, v)));
      EXPECT_NEAR(uv.x(), u, 1e-9);
      EXPECT_NEAR(uv.y(), v, 1e-9);
    }
}

}  // namespace
}  // namespace geneatlas::subdiv
