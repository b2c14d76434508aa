#include "geneatlas/pipeline/processor.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "geneatlas/store/counts.h"
#include "support/shapes.h"

namespace geneatlas::pipeline {
namespace {

using namespace store;

double polygon_area(const std::array<Vec2, 4>& c) { return std::abs(signed_quad_area(c[0], c[1], c[2], c[3])); }

// Cells dropped at known quads of a smoothly deformed level-4 mesh land in those quads,
// each exactly once, and "none" follows the area estimate.
TEST(CountCells, EachCellInTheDeformedQuadThatContainsIt) {
  mesh::QuadMesh m = test::grid(3, 2);
  for (int v = 0; v < m.num_vertices(); ++v) {
    const double x = m.vertices(v, 0), y = m.vertices(v, 1);
    m.vertices.row(v) << 100 * x + 8 * std::sin(y), 100 * y + 5 * std::cos(x);  // µm
  }
  const int level = 4;
  const subdiv::Hierarchy h(m, level);
  const Positions p = h.positions(m.vertices, level);
  const subdiv::Level& fine = h.level(level);

  std::mt19937 rng(5);
  std::vector<LocatedCell> cells;
  CountGrid expected{level, std::vector<CellCounts>(fine.num_quads(), CellCounts{})};
  for (int i = 0; i < 4000; ++i) {
    const int q = static_cast<int>(rng() % fine.num_quads());
    const auto corners = h.quad_corners(p, level, q);
    // A random convex combination of the corners, kept away from the edges.
    std::array<double, 4> w{};
    double sum = 0;
    for (double& x : w) sum += (x = 0.2 + (rng() % 1000) / 1000.0);
    Vec2 point = Vec2::Zero();
    for (int k = 0; k < 4; ++k) point += w[k] / sum * corners[k];
    const auto level_of_cell = static_cast<ExpressionLevel>(rng() % 3);
    cells.push_back({point, level_of_cell});
    ++expected.quads[q][static_cast<int>(level_of_cell)];
  }
  cells.push_back({Vec2(-50, -50), ExpressionLevel::high});  // outside the brain
  // Density so that a quad of mean area expects 20 cells.
  double mean_area = 0;
  for (int q = 0; q < fine.num_quads(); ++q) mean_area += polygon_area(h.quad_corners(p, level, q));
  mean_area /= fine.num_quads();
  const double density = 20.0 / (mean_area * 1e-6);
  std::vector<double> expected_none(fine.num_quads());
  for (int q = 0; q < fine.num_quads(); ++q) {
    const double area = polygon_area(h.quad_corners(p, level, q));
    const double none = density * area * 1e-6 - expected.quads[q][0] - expected.quads[q][1] - expected.quads[q][2];
    expected_none[q] = std::max(0.0, none);
  }

  const QuadCounting counted = count_cells(fine, level, p, cells, polygon_area, density);
  EXPECT_EQ(counted.cells_outside, 1);
  ASSERT_EQ(counted.counts.num_quads(), fine.num_quads());
  for (int q = 0; q < fine.num_quads(); ++q) {
    for (int l = 0; l < 3; ++l) ASSERT_EQ(counted.counts.quads[q][l], expected.quads[q][l]) << "quad " << q;
    ASSERT_LE(std::abs(counted.counts.quads[q][3] - expected_none[q]), 1.0) << "quad " << q;
  }
  // Dithered rounding is unbiased: the whole mesh's none is within 1% of the estimates'
  // sum (rounding each quad to the nearest would not promise that).
  double estimate = 0, stored = 0;
  for (int q = 0; q < fine.num_quads(); ++q) estimate += expected_none[q], stored += counted.counts.quads[q][3];
  EXPECT_NEAR(stored, estimate, 0.01 * estimate);
}

// Quads that each expect a fraction of a cell (0.4) would all round to 0 on their own:
// the dithered rounding keeps the sum of every coarser quad to within one cell.
TEST(CountCells, RoundingKeepsTheSumsOfSmallEstimates) {
  const mesh::QuadMesh m = test::grid(2, 1);
  const int level = 5;
  const subdiv::Hierarchy h(m, level);
  const Positions p = h.positions(m.vertices, level);
  for (const double each : {0.4, 2.4, 0.05}) {
    // The density makes each quad expect `each` cells whatever its area.
    QuadCounting counted = count_cells(h.level(level), level, p, {}, [](const auto&) { return 1.0; }, each * 1e6);
    counted.counts.level = level;
    for (const CellCounts& c : counted.counts.quads) ASSERT_LE(std::abs(c[3] - each), 1.0);
    for (int coarse = 0; coarse < level; ++coarse) {
      const CountGrid g = coarsen(counted.counts, coarse);
      const double children = std::pow(4.0, level - coarse);
      for (const CellCounts& c : g.quads) ASSERT_NEAR(c[3], each * children, 1.0) << each << " at level " << coarse;
    }
  }
}

// Five high cells in a quad that expects two: the three extra come off its siblings' none
// (1 each instead of 2), so the coarse quad holds the 8 expected cells, not 11.
TEST(CountCells, ExcessExpressingCellsComeOffTheNeighboursNone) {
  const mesh::QuadMesh m = test::grid(1, 1);
  const subdiv::Hierarchy h(m, 1);
  const Positions p = h.positions(m.vertices, 1);
  const auto corners = h.quad_corners(p, 1, 0);
  const Vec2 inside = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
  const std::vector<LocatedCell> cells(5, LocatedCell{inside, ExpressionLevel::high});
  const QuadCounting counted = count_cells(h.level(1), 1, p, cells, [](const auto&) { return 2.0; }, 1e6);
  ASSERT_EQ(counted.counts.num_quads(), 4);
  EXPECT_EQ(counted.counts.quads[0], (CellCounts{5, 0, 0, 0}));
  for (int q = 1; q < 4; ++q) EXPECT_EQ(counted.counts.quads[q], (CellCounts{0, 0, 0, 1})) << "quad " << q;
}

// Points on shared edges and vertices are counted once: totals equal the cells inside.
TEST(CountCells, PointsOnSharedEdgesCountOnce) {
  const mesh::QuadMesh m = test::grid(2, 2);
  const subdiv::Hierarchy h(m, 2);
  const Positions p = h.positions(m.vertices, 2);
  std::vector<LocatedCell> cells;
  for (int v = 0; v < p.rows(); ++v) cells.push_back({p.row(v).transpose(), ExpressionLevel::low});
  const QuadCounting counted = count_cells(h.level(2), 2, p, cells, [](const auto&) { return 0.0; }, 0);
  std::uint64_t inside = 0;
  for (const CellCounts& c : counted.counts.quads) inside += total(c);
  EXPECT_EQ(inside + counted.cells_outside, cells.size());
  // Vertices strictly inside the outline must all be found.
  std::uint64_t interior = 0;
  for (int v = 0; v < p.rows(); ++v)
    interior += p(v, 0) > 1e-9 && p(v, 0) < 2 - 1e-9 && p(v, 1) > 1e-9 && p(v, 1) < 2 - 1e-9;
  EXPECT_GE(inside, interior);
  EXPECT_GT(interior, 0u);
}

}  // namespace
}  // namespace geneatlas::pipeline
