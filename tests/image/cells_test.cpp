#include "geneatlas/image/cells.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "geneatlas/image/analysis.h"
#include "synthetic_section.h"
#include "truth.h"

namespace geneatlas::image {
namespace {

// Matching radius: one cell radius (the drawn cells are 3 to 4 px across).
constexpr double kMatchPx = 2.0;

void expect_cells_match(const test::SyntheticSection& section, const char* what) {
  const auto s =
      test::score_cells(analyze_image(section.image).cells.cells, section.cells, kMatchPx);
  std::printf("%s: truth %d detected %d matched %d, F1 %.4f, level accuracy %.4f\n", what, s.truth,
              s.detected, s.matched, s.f1(), s.level_accuracy());
  EXPECT_GE(s.f1(), 0.9) << what;
  EXPECT_GE(s.level_accuracy(), 0.9) << what;
}

TEST(Cells, DetectionAndLevelsMatchTruth) {
  expect_cells_match(test::draw_section(test::typical_section()), "typical section");
}

TEST(Cells, DenseHighExpressionKeepsItsLevel) {
  auto spec = test::typical_section(700, 450, 4);
  spec.expressing_per_mm2 = 4000;
  spec.level_mix = {0.1, 0.2, 1.0};
  expect_cells_match(test::draw_section(spec), "dense high expression");
}

TEST(Cells, SlideWideBrightnessAndTintDoNotShiftLevels) {
  auto spec = test::typical_section(700, 450, 6);
  const auto reference = test::draw_section(spec);
  spec.white = 0.78;       // a dimmer lamp or shorter exposure
  spec.tissue_od += 0.04;  // a darker background stain of the whole slide
  spec.tissue_absorption = {1.1, 1.0, 0.9};
  const auto shifted = test::draw_section(spec);
  expect_cells_match(reference, "reference slide");
  expect_cells_match(shifted, "dim, tinted slide");
  // The same cells get the same levels on both slides.
  const auto a = analyze_image(reference.image).cells.cells;
  std::vector<test::TrueCell> b;
  for (const Cell& c : analyze_image(shifted.image).cells.cells)
    b.push_back({c.position, c.level, c.signal_od});
  const auto agreement = test::score_cells(a, b, 1.0);
  EXPECT_GE(agreement.matched, 0.95 * a.size());
  EXPECT_GE(agreement.level_accuracy(), 0.95);
}

TEST(Cells, UnexpressedGeneGivesAlmostNoCells) {
  auto spec = test::typical_section(700, 450, 7);
  spec.expressing_per_mm2 = 0;
  const auto section = test::draw_section(spec);
  const ImageAnalysis a = analyze_image(section.image);
  const double area_mm2 = a.segmentation.tissue_area_um2 * 1e-6;
  EXPECT_LT(a.cells.cells.size() / area_mm2, 5.0) << a.cells.cells.size() << " false cells";
}

// Adds a round absorber (disc of `radius` px, anti-aliased edge, OD `od` times the
// per-channel `absorption`, B G R) to an 8-bit BGR image: light is multiplied by 10^-OD.
void stamp(cv::Mat& bgr, const Vec2& centre, double radius, double od, const cv::Vec3d& absorption) {
  const int reach = static_cast<int>(std::ceil(radius)) + 1;
  for (int y = static_cast<int>(centre.y()) - reach; y <= static_cast<int>(centre.y()) + reach; ++y)
    for (int x = static_cast<int>(centre.x()) - reach; x <= static_cast<int>(centre.x()) + reach;
         ++x) {
      const double cover = std::clamp(radius + 0.5 - (Vec2(x, y) - centre).norm(), 0.0, 1.0);
      auto& pixel = bgr.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c)
        pixel[c] = cv::saturate_cast<std::uint8_t>(pixel[c] * std::pow(10.0, -od * cover * absorption[c]));
    }
}

// Positions on a grid inside the tissue, at least `margin` px from its edge.
std::vector<Vec2> grid_in_tissue(const test::SyntheticSection& section, int step, int margin) {
  cv::Mat inner;
  cv::erode(section.tissue_mask, inner,
            cv::getStructuringElement(cv::MORPH_RECT, {2 * margin + 1, 2 * margin + 1}));
  std::vector<Vec2> points;
  for (int y = margin; y < inner.rows - margin; y += step)
    for (int x = margin; x < inner.cols - margin; x += step)
      if (inner.at<std::uint8_t>(y, x)) points.emplace_back(x + 0.3, y + 0.6);
  return points;
}

TEST(Cells, OnlyBluePurpleSpecksAreCells) {
  auto spec = test::typical_section(700, 450, 9);
  spec.expressing_per_mm2 = 0;
  const auto section = test::draw_section(spec);
  const std::vector<Vec2> specks = grid_in_tissue(section, 20, 10);
  const auto detected = [&](const cv::Vec3d& absorption) {
    cv::Mat image = section.image.clone();
    for (const Vec2& p : specks) stamp(image, p, 1.7, 0.4, absorption);
    std::vector<test::TrueCell> truth;
    for (const Vec2& p : specks) truth.push_back({p, CellLevel::high, 0.4});
    return test::score_cells(analyze_image(image).cells.cells, truth, kMatchPx).matched;
  };
  const int stain = detected(spec.cell_absorption);  // blue-purple: absorbs red most
  const int brown = detected({1.4, 1.0, 0.6});       // dust: absorbs blue most
  const int grey = detected({1.0, 1.0, 1.0});        // debris
  std::printf("%zu specks found as cells: stain-coloured %d, brown %d, grey %d\n", specks.size(),
              stain, brown, grey);
  ASSERT_GT(specks.size(), 200u);
  EXPECT_GE(stain, 0.95 * specks.size());
  EXPECT_LE(brown, 0.02 * specks.size());
  EXPECT_LE(grey, 0.02 * specks.size());
}

TEST(Cells, FaintCellPressedAgainstADarkOneIsFound) {
  auto spec = test::typical_section(700, 450, 10);
  spec.expressing_per_mm2 = 0;
  const auto section = test::draw_section(spec);
  cv::Mat image = section.image.clone();
  std::vector<test::TrueCell> faint;
  for (const Vec2& p : grid_in_tissue(section, 16, 10)) {
    stamp(image, p, 1.7, 0.8, spec.cell_absorption);  // high
    const Vec2 beside = p + Vec2(3.4, 0.8);           // touching: 3.5 px apart, 3.4 px wide
    stamp(image, beside, 1.7, 0.18, spec.cell_absorption);  // low
    faint.push_back({beside, CellLevel::low, 0.18});
  }
  const auto found = test::score_cells(analyze_image(image).cells.cells, faint, kMatchPx);
  AnalysisOptions plain;  // peaks of the smoothed OD alone
  plain.cells.surround_weight = 0;
  const auto plain_found =
      test::score_cells(analyze_image(image, plain).cells.cells, faint, kMatchPx);
  std::printf("faint cells beside dark ones: %d of %d found (%d without the surround term)\n",
              found.matched, found.truth, plain_found.matched);
  ASSERT_GT(found.truth, 200);
  EXPECT_GE(found.recall(), 0.9);
  EXPECT_LT(plain_found.recall(), found.recall());
}

TEST(Cells, NoneEstimateIsDensityTimesAreaMinusExpressing) {
  EXPECT_DOUBLE_EQ(estimate_none_cells(2e6, 500, 4000), 7500);
  EXPECT_DOUBLE_EQ(estimate_none_cells(1e5, 500, 4000), 0) << "floored at 0";
  EXPECT_DOUBLE_EQ(estimate_none_cells(0, 0, 4000), 0);
}

TEST(Cells, CounterAgreesWithBruteForceInPolygons) {
  const auto section = test::draw_section(test::typical_section(700, 450, 8));
  const ImageAnalysis a = analyze_image(section.image);
  const CellCounter counter(a.segmentation.tissue, a.cells.cells, kDefaultPixelSizeUm, 4000);
  // A square fully inside the tissue, a tilted quad across the outline, a quad outside.
  Positions inside(4, 2), across(4, 2), outside(4, 2);
  inside << 250, 260, 310, 260, 310, 320, 250, 320;
  across << 80, 200, 200, 170, 230, 290, 100, 300;
  outside << 2, 2, 40, 2, 40, 30, 2, 30;
  for (const Positions* quad : {&inside, &across, &outside}) {
    const LevelCounts counts = counter.count(*quad);
    LevelCounts brute{0, 0, 0, 0};
    for (const Cell& c : a.cells.cells) {
      // Convex quads: inside when on the same side of all four edges.
      int positive = 0, negative = 0;
      for (int k = 0; k < 4; ++k) {
        const double s =
            cross(quad->row(k).transpose(), quad->row((k + 1) % 4).transpose(), c.position);
        (s > 0 ? positive : negative)++;
      }
      if (positive == 4 || negative == 4) ++brute[static_cast<int>(c.level)];
    }
    long pixels = 0;
    for (int y = 0; y < a.segmentation.tissue.rows; ++y)
      for (int x = 0; x < a.segmentation.tissue.cols; ++x) {
        if (!a.segmentation.tissue.at<std::uint8_t>(y, x)) continue;
        int positive = 0, negative = 0;
        for (int k = 0; k < 4; ++k)
          (cross(quad->row(k).transpose(), quad->row((k + 1) % 4).transpose(), Vec2(x, y)) > 0
               ? positive
               : negative)++;
        if (positive == 4 || negative == 4) ++pixels;
      }
    for (int level = 1; level <= 3; ++level)
      EXPECT_EQ(counts[level], brute[level]) << "level " << level;
    const double area = counter.tissue_area_um2(*quad);
    const double brute_area = pixels * kDefaultPixelSizeUm * kDefaultPixelSizeUm;
    EXPECT_NEAR(area, brute_area,
                0.03 * brute_area + 60 * kDefaultPixelSizeUm * kDefaultPixelSizeUm);
    EXPECT_EQ(counts[0], std::lround(estimate_none_cells(
                             area, static_cast<int>(brute[1] + brute[2] + brute[3]), 4000)));
  }
  EXPECT_EQ(counter.count(outside)[0], 0);
  EXPECT_NEAR(counter.tissue_area_um2(inside), 60 * 60 * kDefaultPixelSizeUm * kDefaultPixelSizeUm,
              200);
}

}  // namespace
}  // namespace geneatlas::image
