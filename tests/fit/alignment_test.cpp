#include "geneatlas/fit/alignment.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "fit/synthetic.h"
#include "geneatlas/core/error.h"
#include "geneatlas/fit/fitter.h"
#include "support/shapes.h"

namespace geneatlas::fit {
namespace {

TEST(QuadMoments, MatchRectangleFormulas) {
  // Unit grid 4 x 2: area 8, centroid (2, 1), variances w^2/12 and h^2/12.
  const subdiv::Hierarchy h(test::grid(4, 2), 0);
  const Moments m = quad_moments(h.level(0), test::grid(4, 2).vertices);
  EXPECT_NEAR(m.area, 8, 1e-12);
  EXPECT_NEAR(m.centroid.x(), 2, 1e-12);
  EXPECT_NEAR(m.centroid.y(), 1, 1e-12);
  EXPECT_NEAR(m.covariance(0, 0), 16.0 / 12, 1e-12);
  EXPECT_NEAR(m.covariance(1, 1), 4.0 / 12, 1e-12);
  EXPECT_NEAR(m.covariance(0, 1), 0, 1e-12);
}

TEST(MaskMoments, MatchRectangleFormulas) {
  cv::Mat mask(50, 80, CV_8U, cv::Scalar(0));
  mask(cv::Rect(10, 20, 40, 10)).setTo(255);  // x in [10, 50), y in [20, 30)
  const Moments m = mask_moments(mask);
  EXPECT_NEAR(m.area, 400, 1e-9);
  EXPECT_NEAR(m.centroid.x(), 30, 1e-9);
  EXPECT_NEAR(m.centroid.y(), 25, 1e-9);
  EXPECT_NEAR(m.covariance(0, 0), 1600.0 / 12, 1e-6);
  EXPECT_NEAR(m.covariance(1, 1), 100.0 / 12, 1e-6);
}

TEST(OverlapError, CountsPixelsInExactlyOneMask) {
  cv::Mat tissue(40, 40, CV_8U, cv::Scalar(0)), outline(40, 40, CV_8U, cv::Scalar(0));
  tissue(cv::Rect(0, 0, 20, 20)).setTo(1);
  outline(cv::Rect(10, 0, 20, 20)).setTo(255);  // overlaps half: 200 + 200 pixels differ
  EXPECT_NEAR(overlap_error(outline, tissue), 1.0, 1e-12);
  EXPECT_NEAR(overlap_error(tissue * 255, tissue), 0.0, 1e-12);
  EXPECT_NEAR(overlap_error(cv::Mat::zeros(40, 40, CV_8U), tissue), 1.0, 1e-12);
  EXPECT_THROW(overlap_error(cv::Mat::zeros(10, 10, CV_8U), tissue), Error);
}

TEST(TrimmedOutlineDistance, IgnoresTheFarthestPointsAndVertices) {
  // A 100 x 100 square outline with a vertex every 10 units; points 2 units outside it.
  Positions square(40, 2);
  std::vector<int> loop;
  for (int i = 0; i < 40; ++i) {
    const int side = i / 10, t = 10 * (i % 10);
    const Vec2 corners[4] = {{0, 0}, {100, 0}, {100, 100}, {0, 100}};
    const Vec2 directions[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
    square.row(i) = (corners[side] + t * directions[side]).transpose();
    loop.push_back(i);
  }
  std::vector<Vec2> points;
  for (int t = 5; t < 100; t += 10) {
    points.emplace_back(t, -2), points.emplace_back(102, t), points.emplace_back(t, 102), points.emplace_back(-2, t);
  }
  auto as_positions = [](const std::vector<Vec2>& v) {
    Positions p(v.size(), 2);
    for (std::size_t i = 0; i < v.size(); ++i) p.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
    return p;
  };
  // Every point is 2 from the outline; every vertex is sqrt(2^2 + 5^2) from its nearest
  // point (the corners farther, but they are the trimmed 10%).
  const double near_vertex = std::sqrt(29.0);
  EXPECT_NEAR(trimmed_outline_distance(as_positions(points), {loop}, square, 0.9), 2 + near_vertex, 1e-9);
  // Debris far from the outline: 4 of 44 points, dropped by keeping the closest 90%.
  for (int i = 0; i < 4; ++i) points.emplace_back(300 + i, 300);
  EXPECT_NEAR(trimmed_outline_distance(as_positions(points), {loop}, square, 0.9), 2 + near_vertex, 1e-9);
  EXPECT_GT(trimmed_outline_distance(as_positions(points), {loop}, square, 1.0), 2 + near_vertex + 10);
  EXPECT_THROW(trimmed_outline_distance(Positions(0, 2), {loop}, square, 0.9), Error);
}

// The grid search (grid_index.h) against the brute-force definition, on random point
// clouds and outlines, some far apart, some with many points on one spot.
TEST(TrimmedOutlineDistance, EqualsTheBruteForceDistances) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0, 1);
  for (int trial = 0; trial < 40; ++trial) {
    const int n_points = 1 + static_cast<int>(rng() % 300), n_vertices = 3 + static_cast<int>(rng() % 200);
    const double spread = trial % 4 == 0 ? 1e-3 : 100;  // some clouds nearly one point
    Positions points(n_points, 2), positions(n_vertices, 2);
    for (int j = 0; j < n_points; ++j) points.row(j) << spread * unit(rng), spread * unit(rng) + (trial % 3 == 0 ? 500 : 0);
    for (int v = 0; v < n_vertices; ++v) positions.row(v) << 100 * unit(rng), 100 * unit(rng);
    if (trial % 5 == 1) points.row(0) << 1e9, 50;  // an extent that caps the grid at 4096 columns
    std::vector<std::vector<int>> loops(1 + trial % 3);
    for (int v = 0; v < n_vertices; ++v) loops[static_cast<std::size_t>(v) % loops.size()].push_back(v);
    const double keep = 0.5 + 0.5 * unit(rng);
    // Brute force: every point against every segment, every vertex against every point.
    const auto segment_distance = [](const Vec2& p, const Vec2& a, const Vec2& b) {
      const Vec2 ab = b - a;
      const double t = ab.squaredNorm() > 0 ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0.0;
      return (a + t * ab - p).norm();
    };
    std::vector<double> to_outline, to_points;
    for (int j = 0; j < n_points; ++j) {
      double best = std::numeric_limits<double>::max();
      for (const auto& loop : loops)
        for (std::size_t i = 0; i < loop.size(); ++i)
          best = std::min(best, segment_distance(points.row(j).transpose(), positions.row(loop[i]).transpose(),
                                                 positions.row(loop[(i + 1) % loop.size()]).transpose()));
      to_outline.push_back(best);
    }
    for (const auto& loop : loops)
      for (int v : loop) {
        double best = std::numeric_limits<double>::max();
        for (int j = 0; j < n_points; ++j) best = std::min(best, (positions.row(v) - points.row(j)).norm());
        to_points.push_back(best);
      }
    const auto mean_of_smallest = [keep](std::vector<double> d) {
      std::sort(d.begin(), d.end());
      const std::size_t n = std::max<std::size_t>(1, static_cast<std::size_t>(keep * d.size()));
      double sum = 0;
      for (std::size_t i = 0; i < n; ++i) sum += d[i];
      return sum / static_cast<double>(n);
    };
    EXPECT_NEAR(trimmed_outline_distance(points, loops, positions, keep), mean_of_smallest(to_outline) + mean_of_smallest(to_points),
                1e-9)
        << "trial " << trial;
  }
}

TEST(Outline, LoopBoundsTheSameAreaAsTheQuads) {
  const atlas::Atlas egg = test::egg_atlas(12, 8);
  const subdiv::Hierarchy h(egg.mesh, 3);
  const auto loops = outline_loops(h, subdiv::extract_crease_curves(h), 3);
  ASSERT_EQ(loops.size(), 1u);
  const Positions level = h.positions(egg.mesh.vertices, 3);
  const viz::PixelMap map = test::pose(0, 20, false, Vec2(300, 200));
  const Positions pixels = viz::to_pixels(level, map);
  const cv::Size size(600, 400);
  const cv::Mat by_outline = rasterize_outline(loops, pixels, size);
  const cv::Mat by_quads = viz::rasterize_regions(h.level(3), pixels, {0, 1, 2, 3}, size) != 0;
  // Same region up to pixels along the edge.
  EXPECT_LT(overlap_error(by_outline, by_quads), 0.005);
  // Brain on the left in the atlas frame: the loop runs counter-clockwise there.
  double twice_area = 0;
  for (std::size_t i = 0; i < loops[0].size(); ++i) {
    const auto a = level.row(loops[0][i]), b = level.row(loops[0][(i + 1) % loops[0].size()]);
    twice_area += a.x() * b.y() - b.x() * a.y();
  }
  EXPECT_GT(twice_area, 0);
}

struct PoseCase {
  double degrees;
  double um_per_px;
  bool mirrored;
};

class PcaAlignment : public testing::TestWithParam<PoseCase> {};

TEST_P(PcaAlignment, RecoversAKnownRotationScaleAndMirror) {
  const PoseCase c = GetParam();
  const atlas::Atlas egg = test::egg_atlas(12, 8);
  const viz::PixelMap truth = test::pose(c.degrees, c.um_per_px, c.mirrored, Vec2(400, 350));
  const test::SyntheticCase synthetic = test::make_case(egg, truth, 0.0, cv::Size(800, 700));
  FitOptions options;
  options.local_fit = false;
  const FitResult result = Fitter(egg, options).fit(synthetic.image);
  EXPECT_LT((result.affine.linear - truth.linear).norm() / truth.linear.norm(), 0.01)
      << result.affine.linear << "\nvs\n" << truth.linear;
  EXPECT_LT((result.affine.offset - truth.offset).norm(), 2.0);
  EXPECT_LT(result.error_affine, 0.01);
  EXPECT_FALSE(result.flagged) << (result.reasons.empty() ? "" : result.reasons[0]);
}

INSTANTIATE_TEST_SUITE_P(Poses, PcaAlignment,
                         testing::Values(PoseCase{0, 20, false}, PoseCase{30, 20, false}, PoseCase{-75, 25, false},
                                         PoseCase{160, 18, false}, PoseCase{0, 20, true}, PoseCase{110, 22, true}));

}  // namespace
}  // namespace geneatlas::fit
