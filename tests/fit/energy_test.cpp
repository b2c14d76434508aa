#include "geneatlas/fit/energy.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "fit/synthetic.h"
#include "support/shapes.h"

namespace geneatlas::fit {
namespace {

Positions map_positions(const Positions& p, const std::function<Vec2(const Vec2&)>& f) {
  Positions out(p.rows(), 2);
  for (Eigen::Index i = 0; i < p.rows(); ++i) out.row(i) = f(p.row(i).transpose()).transpose();
  return out;
}

TEST(DeformationEnergy, ZeroForAffineMapsPositiveOtherwise) {
  const atlas::Atlas egg = test::egg_atlas(12, 8);
  const int k = 3;
  const subdiv::Hierarchy h(egg.mesh, k);
  const Positions p = h.positions(egg.mesh.vertices, k);
  const SparseMatrix d = deformation_operator(h.level(k), p);
  EXPECT_GT(d.rows(), 2 * h.level(k).num_quads());  // diagonal pairs plus interior edges

  Eigen::Matrix2d a;
  a << 0.7, -1.3, 0.4, 0.9;
  const Positions affine = map_positions(p, [&](const Vec2& x) { return Vec2(a * x + Vec2(120, -45)); });
  const Positions bent = map_positions(p, [&](const Vec2& x) { return Vec2(x + Vec2(0, 2e-4 * x.x() * x.x())); });
  const double bent_energy = deformation_energy(d, bent, k);
  EXPECT_GT(bent_energy, 0);
  EXPECT_LT(deformation_energy(d, affine, k), 1e-12 * bent_energy);
  EXPECT_LT(deformation_energy(d, p, k), 1e-12 * bent_energy);
}

TEST(DeformationEnergy, ConvergesUnderSubdivisionWithTheQuarterScaling) {
  // The paper: E_d^k diverges as k grows, but 4^-k E_d^k converges.
  const atlas::Atlas egg = test::egg_atlas(12, 8);
  std::vector<double> energies;
  for (int k = 2; k <= 5; ++k) {
    const subdiv::Hierarchy h(egg.mesh, k);
    const Positions p = h.positions(egg.mesh.vertices, k);
    const Positions bent = map_positions(p, [](const Vec2& x) { return Vec2(x + Vec2(1e-4 * x.y() * x.y(), 2e-4 * x.x() * x.x())); });
    energies.push_back(deformation_energy(deformation_operator(h.level(k), p), bent, k));
  }
  for (std::size_t i = 1; i < energies.size(); ++i) EXPECT_NEAR(energies[i] / energies[i - 1], 1.0, 0.1) << i;
}

TEST(FitEnergy, InvariantToTangentialSlidingQuadraticAlongTheNormal) {
  // Data points on the line y = 5 with normals (0, 1); the matched vertex slides along it.
  Positions points(3, 2), normals(3, 2), vertices(1, 2);
  points << 0, 5, 1, 5, 2, 5;
  normals << 0, 1, 0, 1, 0, 1;
  vertices << 1, 4;
  const std::vector<Correspondence> matches = {{0, 0, 1.0}, {1, 0, 0.5}, {2, 0, 1.0}};
  const double at_rest = fit_energy(matches, points, normals, vertices);
  EXPECT_NEAR(at_rest, 2.5, 1e-12);  // (1 + 0.5 + 1) * 1^2
  for (double t : {-30.0, 0.5, 7.0}) {
    Positions slid = vertices;
    slid(0, 0) += t;
    EXPECT_NEAR(fit_energy(matches, points, normals, slid), at_rest, 1e-12);
  }
  Positions pushed = vertices;
  pushed(0, 1) += 3;  // now 2 above the line
  EXPECT_NEAR(fit_energy(matches, points, normals, pushed), 2.5 * 4, 1e-12);
}

TEST(FitEnergy, QuadraticFormEqualsTheSum) {
  std::mt19937 random(7);
  std::uniform_real_distribution<double> uniform(-10, 10);
  const int num_points = 40, num_vertices = 6;
  Positions points(num_points, 2), normals(num_points, 2), vertices(num_vertices, 2);
  std::vector<Correspondence> matches;
  for (int j = 0; j < num_points; ++j) {
    const double angle = uniform(random);
    points.row(j) << uniform(random), uniform(random);
    normals.row(j) << std::cos(angle), std::sin(angle);
    matches.push_back({j, j % num_vertices, 0.1 + 0.02 * j});
  }
  for (int v = 0; v < num_vertices; ++v) vertices.row(v) << uniform(random), uniform(random);
  const FitQuadratic q = fit_quadratic(matches, points, normals, num_vertices);
  EXPECT_NEAR(evaluate(q, vertices), fit_energy(matches, points, normals, vertices), 1e-9);
}

TEST(MatchPoints, NearestVertexInsideTheNormalConeAndRadius) {
  Positions points(2, 2), normals(2, 2), vertices(3, 2), vertex_normals(3, 2);
  points << 0, 0, 100, 100;
  normals << 1, 0, 1, 0;
  vertices << 1, 0, 3, 0, 4, 0;  // the nearest is 60 degrees off, the next 30, the last 0
  const double c60 = std::cos(M_PI / 3), s60 = std::sin(M_PI / 3), c30 = std::cos(M_PI / 6), s30 = std::sin(M_PI / 6);
  vertex_normals << c60, s60, c30, -s30, 1, 0;
  const std::vector<Correspondence> matches = match_points(points, normals, vertices, vertex_normals, {45, 10, false});
  ASSERT_EQ(matches.size(), 1u);  // the second point has no vertex within the radius
  EXPECT_EQ(matches[0].point, 0);
  EXPECT_EQ(matches[0].vertex, 1);
  EXPECT_NEAR(matches[0].weight, std::cos(M_PI / 3), 1e-12);  // cos(2 * 30 degrees)

  Positions flipped = normals * -1;
  EXPECT_TRUE(match_points(points, flipped, vertices, vertex_normals, {45, 10, false}).empty());
  const auto either = match_points(points, flipped, vertices, vertex_normals, {45, 10, true});
  ASSERT_EQ(either.size(), 1u);
  EXPECT_EQ(either[0].vertex, 1);
}

// The grid search against the brute-force definition: random points, normals and
// vertices, on a lattice for some trials so that equally near vertices (ties) occur, and
// points far outside the vertices' extent.
TEST(MatchPoints, EqualsTheBruteForceScan) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(0, 1);
  for (int trial = 0; trial < 40; ++trial) {
    const int n_points = 1 + static_cast<int>(rng() % 400), n_vertices = 1 + static_cast<int>(rng() % 300);
    const bool lattice = trial % 2 == 0;
    const auto coordinate = [&](double extent) { return lattice ? std::floor(unit(rng) * 8) * extent / 8 : unit(rng) * extent; };
    Positions points(n_points, 2), normals(n_points, 2), vertices(n_vertices, 2), vertex_normals(n_vertices, 2);
    for (int j = 0; j < n_points; ++j) {
      points.row(j) << coordinate(300) - 100, coordinate(300) - 100;
      const double angle = lattice ? std::floor(unit(rng) * 4) * M_PI / 2 : unit(rng) * 2 * M_PI;
      normals.row(j) << std::cos(angle), std::sin(angle);
    }
    for (int v = 0; v < n_vertices; ++v) {
      vertices.row(v) << coordinate(100), coordinate(100);
      const double angle = lattice ? std::floor(unit(rng) * 4) * M_PI / 2 : unit(rng) * 2 * M_PI;
      vertex_normals.row(v) << std::cos(angle), std::sin(angle);
    }
    const MatchOptions options{45, 5 + 30 * unit(rng), trial % 3 == 0};
    std::vector<Correspondence> want;
    const double min_cos = std::cos(options.max_angle_degrees * M_PI / 180);
    for (int j = 0; j < n_points; ++j) {
      double best = options.max_distance * options.max_distance, best_cos = 0;
      int best_vertex = -1;
      for (int v = 0; v < n_vertices; ++v) {
        const double d2 = (vertices.row(v) - points.row(j)).squaredNorm();
        double c = normals.row(j).dot(vertex_normals.row(v));
        if (options.either_sign) c = std::abs(c);
        if (d2 <= best && c >= min_cos) best = d2, best_vertex = v, best_cos = c;
      }
      if (best_vertex >= 0) want.push_back({j, best_vertex, 2 * best_cos * best_cos - 1});
    }
    const std::vector<Correspondence> got = match_points(points, normals, vertices, vertex_normals, options);
    ASSERT_EQ(got.size(), want.size()) << "trial " << trial;
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].point, want[i].point) << "trial " << trial;
      EXPECT_EQ(got[i].vertex, want[i].vertex) << "trial " << trial;
      EXPECT_EQ(got[i].weight, want[i].weight) << "trial " << trial;
    }
  }
}

TEST(RejectOutliers, DropsMatchesFarAlongTheNormalRelativeToTheMedian) {
  // Points on the line y = 0 with normals (0, 1); vertex v at height offsets[v].
  const std::vector<double> offsets = {0.5, -1, 1.5, -0.8, 1, 40, -60, 0.2};
  const int n = static_cast<int>(offsets.size());
  Positions points(n, 2), normals(n, 2), vertices(n, 2);
  std::vector<Correspondence> matches;
  for (int i = 0; i < n; ++i) {
    points.row(i) << 10.0 * i, 0;
    normals.row(i) << 0, 1;
    vertices.row(i) << 10.0 * i + 3, offsets[i];  // the tangential offset does not count
    matches.push_back({i, i, 1.0});
  }
  const std::vector<double> residuals = normal_residuals(matches, points, normals, vertices);
  for (int i = 0; i < n; ++i) EXPECT_DOUBLE_EQ(residuals[i], -offsets[i]);
  // |residuals| sorted: 0.2 0.5 0.8 1 1 1.5 40 60; the upper median is 1, so the limit is 4.
  const std::vector<Correspondence> kept = reject_outliers(matches, points, normals, vertices, 4, 0.1);
  ASSERT_EQ(kept.size(), 6u);
  for (const Correspondence& m : kept) EXPECT_LT(std::abs(offsets[m.vertex]), 4);
  // A floor above the far ones keeps all; factor 0 is the paper's (no rejection).
  EXPECT_EQ(reject_outliers(matches, points, normals, vertices, 4, 100).size(), matches.size());
  EXPECT_EQ(reject_outliers(matches, points, normals, vertices, 0, 0.1).size(), matches.size());
}

TEST(CurveNormals, OutwardOnACounterClockwiseLoopAndFlippedByTheSign) {
  // Unit square, counter-clockwise (y up): outward normal at the midpoint of the bottom is -y.
  Positions square(8, 2);
  square << 0, 0, 1, 0, 2, 0, 2, 1, 2, 2, 1, 2, 0, 2, 0, 1;
  const CurveVertices loop = loop_vertices({{0, 1, 2, 3, 4, 5, 6, 7}});
  const Positions up = curve_normals(loop, square, 1.0);
  EXPECT_NEAR(up(1, 0), 0, 1e-12);
  EXPECT_NEAR(up(1, 1), -1, 1e-12);
  EXPECT_NEAR(up(3, 0), 1, 1e-12);
  EXPECT_NEAR(curve_normals(loop, square, -1.0)(3, 0), -1, 1e-12);
}

}  // namespace
}  // namespace geneatlas::fit
