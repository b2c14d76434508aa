#include "geneatlas/image/boundary.h"

#include <gtest/gtest.h>

#include <cmath>

#include "geneatlas/image/analysis.h"
#include "synthetic_section.h"
#include "truth.h"

namespace geneatlas::image {
namespace {

TEST(Boundary, PointsLieOnTheTrueOutlineWithOutwardNormals) {
  const auto section = test::draw_section(test::typical_section());
  const ImageAnalysis a = analyze_image(section.image);
  const auto score = test::score_boundary(a.boundary, section.spec.pieces);
  std::printf(
      "boundary: %d points, mean distance %.3f px (max %.3f), normal error median %.2f deg (max "
      "%.2f)\n",
      a.boundary.size(), score.mean_distance_px, score.max_distance_px,
      score.median_normal_error_deg, score.max_normal_error_deg);
  EXPECT_LE(score.mean_distance_px, 1.0);
  EXPECT_LE(score.max_distance_px, 3.0);
  EXPECT_LE(score.median_normal_error_deg, 5.0);
  EXPECT_LT(score.max_normal_error_deg, 45.0) << "a normal flipped or went astray";
  // Both the brain and the detached bulb are outlined; spacing is the requested 10 µm.
  EXPECT_EQ(std::count(a.boundary.piece.begin(), a.boundary.piece.end(), 1) > 10, true);
  double length = 0;
  for (const auto& e : section.spec.pieces)
    length += std::numbers::pi * (3 * (e.a + e.b) - std::sqrt((3 * e.a + e.b) * (e.a + 3 * e.b)));
  EXPECT_NEAR(a.boundary.size() * 10.0 / kDefaultPixelSizeUm, length, 0.03 * length);
}

TEST(Boundary, NoisyEdgeDoesNotFlipNormals) {
  auto spec = test::typical_section(700, 450, 5);
  spec.noise = 8;  // about 0.015 OD per pixel, against tissue of 0.05 OD
  spec.tissue_od = 0.05;
  const auto section = test::draw_section(spec);
  const ImageAnalysis a = analyze_image(section.image);
  const auto score = test::score_boundary(a.boundary, spec.pieces);
  EXPECT_LE(score.mean_distance_px, 1.0);
  EXPECT_LE(score.median_normal_error_deg, 5.0);
  EXPECT_LT(score.max_normal_error_deg, 45.0);
}

TEST(Boundary, ConcaveOutlineOfTwoLobes) {
  // Cerebrum and cerebellum: two overlapping ellipses make one piece with two notches.
  auto spec = test::typical_section(800, 500, 9);
  spec.pieces = {{{330, 250}, 230, 160, 0.1}, {{600, 300}, 120, 110, 0}};
  spec.holes.clear();
  const auto section = test::draw_section(spec);
  const ImageAnalysis a = analyze_image(section.image);
  ASSERT_EQ(a.segmentation.outlines.size(), 1u);
  EXPECT_GE(test::dice(a.segmentation.mask, section.outline_mask), 0.99);
  const auto score = test::score_boundary(a.boundary, spec.pieces);
  std::printf(
      "two lobes: mean distance %.3f px (max %.3f), normal error median %.2f deg (max %.1f)\n",
      score.mean_distance_px, score.max_distance_px, score.median_normal_error_deg,
      score.max_normal_error_deg);
  EXPECT_LE(score.mean_distance_px, 1.0);
  EXPECT_LE(score.median_normal_error_deg, 5.0);
  EXPECT_LT(score.max_normal_error_deg, 90.0) << "even at the notches a normal points outward";
}

TEST(Boundary, MicrometreCoordinatesScaleByThePixelSize) {
  Positions px(2, 2);
  px << 10, 20, 0.5, 3;
  const Positions um = to_um(px, 3.3);
  EXPECT_DOUBLE_EQ(um(0, 0), 33.0);
  EXPECT_DOUBLE_EQ(um(1, 1), 9.9);
}

TEST(InternalEdges, FollowADarkerRegionWithNormalsTowardTheLighterSide) {
  auto spec = test::typical_section(800, 520, 3);
  const test::Ellipse region{{430, 340}, 110, 55, -0.2};  // clear of the hole and the outline
  spec.dark_regions = {region};
  spec.dark_region_od = 0.05;
  spec.expressing_per_mm2 = 600;
  const auto section = test::draw_section(spec);
  AnalysisOptions options;
  options.find_internal_edges = true;
  const ImageAnalysis a = analyze_image(section.image, options);
  ASSERT_GT(a.internal.size(), 50);
  const auto score = test::score_boundary(a.internal, {region});
  int near = 0;
  for (int i = 0; i < a.internal.size(); ++i)
    if (std::abs(region.signed_distance(a.internal.points.row(i).transpose())) < 3) ++near;
  std::printf(
      "internal edges: %d points, %.1f%% within 3 px of the region, normal error median %.1f deg\n",
      a.internal.size(), 100.0 * near / a.internal.size(), score.median_normal_error_deg);
  EXPECT_GE(near, 0.9 * a.internal.size());
  EXPECT_LE(score.median_normal_error_deg, 10.0);
  // Most of the region's outline is covered (one point per 10 µm where found).
  const double length =
      std::numbers::pi * (3 * (region.a + region.b) -
                          std::sqrt((3 * region.a + region.b) * (region.a + 3 * region.b)));
  EXPECT_GE(near, 0.6 * length * kDefaultPixelSizeUm / 10.0);
  // Without the region, texture and cells alone give (almost) no edges.
  spec.dark_regions.clear();
  EXPECT_LT(analyze_image(test::draw_section(spec).image, options).internal.size(), 10);
}

}  // namespace
}  // namespace geneatlas::image
