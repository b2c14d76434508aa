// Validation of atlas meshes: every kind of bad input is rejected with a message that
// names the offending element.
#include "geneatlas/mesh/quad_mesh.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "geneatlas/core/error.h"
#include "support/shapes.h"

namespace geneatlas::mesh {
namespace {

using ::testing::HasSubstr;

// The message of the Error that validate throws ("" when it accepts the mesh).
std::string validation_error(const QuadMesh& m, const ValidationOptions& options = {}) {
  try {
    validate(m, options);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Two unit quads side by side: vertices 0 1 2 / 3 4 5 (bottom / top), quads 0 (left) and
// 1 (right), one region, boundary creased.
QuadMesh two_quads() { return test::grid(2, 1); }

TEST(Validate, AcceptsEveryNamedShape) {
  for (const auto& m : {test::grid(3, 2), test::single_crease(4, 3, 2), test::t_junction(4), test::figure4(),
                        test::extraordinary(3), test::extraordinary(5), test::region_touching_boundary(4),
                        test::crease_network(), test::jittered(test::crease_network(), 0.15, 1)})
    EXPECT_EQ(validation_error(m), "");
}

TEST(Validate, NamesAQuadWithAVertexIndexOutOfRange) {
  QuadMesh m = two_quads();
  m.quads[1][2] = 99;
  EXPECT_THAT(validation_error(m), HasSubstr("quad 1 has vertex index 99 outside [0, 6)"));
  m.quads[1][2] = -1;
  EXPECT_THAT(validation_error(m), HasSubstr("quad 1 has vertex index -1"));
}

TEST(Validate, NamesAQuadThatRepeatsAVertex) {
  QuadMesh m = two_quads();
  m.quads[0] = {0, 1, 4, 1};
  EXPECT_THAT(validation_error(m), HasSubstr("quad 0 repeats vertex 1"));
}

TEST(Validate, NamesCreaseEdgesAndCreaseVerticesOutOfRangeOrOffTheMesh) {
  QuadMesh m = two_quads();
  m.crease_edges.push_back({0, 42});
  EXPECT_THAT(validation_error(m), HasSubstr("crease edge 6 (0, 42) has a vertex index outside"));
  m.crease_edges.back() = {0, 4};  // a diagonal, not an edge
  EXPECT_THAT(validation_error(m), HasSubstr("crease edge 6 (0, 4) is not an edge of any quad"));
  m = two_quads();
  m.crease_vertices.push_back(6);
  EXPECT_THAT(validation_error(m), HasSubstr("crease vertex 4 has index 6 outside [0, 6)"));
}

TEST(Validate, NamesADegenerateQuad) {
  QuadMesh m = test::grid(3, 1);
  // Quad 1 (vertices 1 2 6 5) collapsed onto a segment.
  m.vertices.row(5) = m.vertices.row(1);
  m.vertices.row(6) = m.vertices.row(2);
  EXPECT_THAT(validation_error(m), HasSubstr("quad 1 is degenerate"));
}

TEST(Validate, NamesAnInvertedQuad) {
  // Every quad clockwise: orientation is consistent, but each quad is inverted.
  QuadMesh m = two_quads();
  m.vertices.col(1) *= -1;
  EXPECT_THAT(validation_error(m), HasSubstr("quad 0 is inverted"));
  // One quad folded over its neighbour.
  m = test::grid(3, 1);
  m.vertices.row(6) << 0.5, 0.5;
  m.vertices.row(2) << 0.5, 0.2;
  EXPECT_THAT(validation_error(m), HasSubstr("is inverted"));
}

TEST(Validate, NamesANonManifoldEdge) {
  QuadMesh m = two_quads();
  // A third quad on edge (1, 4), hanging off to the side.
  const int a = m.num_vertices(), b = a + 1;
  m.vertices.conservativeResize(a + 2, 2);
  m.vertices.row(a) << 1.5, -0.5;
  m.vertices.row(b) << 1.5, 0.5;
  m.quads.push_back({1, a, b, 4});
  m.quad_regions.push_back(0);
  EXPECT_THAT(validation_error(m), HasSubstr("edge (4, 1) is shared by more than two quads (0, 1, 2)"));
}

TEST(Validate, NamesInconsistentOrientation) {
  QuadMesh m = two_quads();
  std::reverse(m.quads[1].begin(), m.quads[1].end());
  EXPECT_THAT(validation_error(m), HasSubstr("quads 0 and 1 traverse edge"));
  EXPECT_THAT(validation_error(m), HasSubstr("inconsistent orientation"));
}

TEST(Validate, NamesABoundaryEdgeThatIsNotACrease) {
  QuadMesh m = two_quads();
  std::erase(m.crease_edges, EdgePair{2, 5});
  EXPECT_THAT(validation_error(m), HasSubstr("boundary edge (2, 5) of quad 1 is not a crease edge"));
}

TEST(Validate, NamesARegionChangeAcrossANonCreaseEdge) {
  QuadMesh m = two_quads();
  m.quad_regions[1] = 3;
  EXPECT_THAT(validation_error(m),
              HasSubstr("edge (1, 4) separates quad 0 (region 0) from quad 1 (region 3) but is not a crease edge"));
  m.crease_edges.push_back({1, 4});
  EXPECT_EQ(validation_error(m), "");
}

TEST(Validate, NamesUnknownRegionIds) {
  QuadMesh m = test::single_crease(4, 2, 2);
  ValidationOptions options;
  options.known_region_ids = {0, 2};
  EXPECT_THAT(validation_error(m, options), HasSubstr("quad 2 has region id 1, which the region table does not define"));
  options.known_region_ids = {0, 1};
  EXPECT_EQ(validation_error(m, options), "");
}

TEST(Validate, NamesSizeMismatchesAndNonFinitePositions) {
  QuadMesh m = two_quads();
  m.quad_regions.pop_back();
  EXPECT_THAT(validation_error(m), HasSubstr("quad_regions has 1 entries but there are 2 quads"));
  m = two_quads();
  m.vertices(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(validation_error(m), HasSubstr("vertex 3 has a non-finite position"));
  EXPECT_THAT(validation_error(QuadMesh{}), HasSubstr("no quads"));
}

TEST(EdgeTopology, ListsEachEdgeOnceWithItsQuads) {
  const QuadMesh m = test::grid(3, 2);
  const EdgeTopology topo = build_edge_topology(m);
  // (nx+1) ny vertical + nx (ny+1) horizontal edges.
  ASSERT_EQ(topo.edges.size(), 4u * 2 + 3u * 3);
  int boundary = 0;
  for (std::size_t e = 0; e < topo.edges.size(); ++e) {
    EXPECT_LT(topo.edges[e][0], topo.edges[e][1]);
    boundary += topo.is_boundary(static_cast<int>(e));
    EXPECT_TRUE(topo.edge_is_crease[e] == topo.is_boundary(static_cast<int>(e)));
  }
  EXPECT_EQ(boundary, 10);
  for (int q = 0; q < m.num_quads(); ++q)
    for (int i = 0; i < 4; ++i) {
      const auto [a, b] = topo.edges[topo.quad_edges[q][i]];
      const int from = m.quads[q][i], to = m.quads[q][(i + 1) % 4];
      EXPECT_EQ(std::minmax(from, to), std::minmax(a, b));
    }
}

}  // namespace
}  // namespace geneatlas::mesh
