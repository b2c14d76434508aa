#include "geneatlas/image/cells.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>

#include <gtest/gtest.h>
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

TEST(Cells, SpecksOfAnotherColourThanTheStainAreNotCells) {
  auto spec = test::typical_section(700, 450, 9);
  spec.expressing_per_mm2 = 0;
  const auto section = test::draw_section(spec);
  // Stain-coloured specks on a grid teach the image its stain; sparser specks of another
  // colour sit between them.
  const std::vector<Vec2> stained = grid_in_tissue(section, 20, 10);
  std::vector<Vec2> others;
  for (const Vec2& p : grid_in_tissue(section, 40, 20)) others.push_back(p);  // 14 px from any
  const auto found = [&](const cv::Vec3d& absorption) {
    cv::Mat image = section.image.clone();
    for (const Vec2& p : stained) stamp(image, p, 1.7, 0.45, spec.cell_absorption);
    for (const Vec2& p : others) stamp(image, p, 1.7, 0.45, absorption);
    const auto cells = analyze_image(image).cells.cells;
    std::vector<test::TrueCell> a, b;
    for (const Vec2& p : stained) a.push_back({p, CellLevel::medium, 0.45});
    for (const Vec2& p : others) b.push_back({p, CellLevel::medium, 0.45});
    return std::pair{test::score_cells(cells, a, kMatchPx).matched,
                     test::score_cells(cells, b, kMatchPx).matched};
  };
  const auto [stain_with_brown, brown] = found({1.4, 1.0, 0.6});  // dust: absorbs blue most
  const auto [stain_with_grey, grey] = found({1.0, 1.0, 1.0});    // debris
  std::printf("%zu stain specks found %d / %d; %zu others found: brown %d, grey %d\n",
              stained.size(), stain_with_brown, stain_with_grey, others.size(), brown, grey);
  ASSERT_GT(others.size(), 40u);
  EXPECT_GE(stain_with_brown, 0.95 * stained.size());
  EXPECT_GE(stain_with_grey, 0.95 * stained.size());
  EXPECT_LE(brown, 0.05 * others.size());
  EXPECT_LE(grey, 0.05 * others.size());
}

TEST(Cells, StainColourIsLearntSoDabAndGreyImagesCount) {
  auto dab = test::typical_section(700, 450, 11);
  dab.cell_absorption = {1.4, 1.0, 0.6};  // brown: absorbs blue most
  expect_cells_match(test::draw_section(dab), "DAB-brown cells");
  // A grey image weighs the channels by luminance, not equally: the cells' OD reads up to
  // 13% above its colour mean, so levels near a threshold move; detection does not.
  auto grey = test::typical_section(700, 450, 12);
  grey.grey = true;
  const auto section = test::draw_section(grey);
  const auto s = test::score_cells(analyze_image(section.image).cells.cells, section.cells, kMatchPx);
  std::printf("grey image: F1 %.4f, level accuracy %.4f\n", s.f1(), s.level_accuracy());
  EXPECT_GE(s.f1(), 0.9);
  EXPECT_GE(s.level_accuracy(), 0.8);
}

// The band between two ellipses around the section's centre: a granule layer.
double band_radius(const cv::Mat& image, const Vec2& p) {
  return std::hypot((p.x() - 0.45 * image.cols) / 1.6, p.y() - 0.55 * image.rows);
}
constexpr double kBandInner = 60, kBandOuter = 68;

// Cells of radius 1.5 px packed closer than their diameter (2.6 px apart, hexagonal) in the
// band, as in a granule layer where the peaks of touching cells merge. Returns the centres.
std::vector<Vec2> stamp_dense_band(cv::Mat& image, const test::SyntheticSection& section,
                                   const std::function<double(const Vec2&)>& od, const cv::Vec3d& absorption) {
  constexpr double kSpacing = 2.6;
  std::vector<Vec2> centres;
  int row = 0;
  for (double y = 0; y < image.rows; y += kSpacing * 0.866, ++row)
    for (double x = row % 2 ? kSpacing / 2 : 0; x < image.cols; x += kSpacing) {
      const Vec2 p(x, y);
      const double r = band_radius(image, p);
      if (r < kBandInner || r > kBandOuter ||
          !section.tissue_mask.at<std::uint8_t>(static_cast<int>(y), static_cast<int>(x)))
        continue;
      stamp(image, p, 1.5, od(p), absorption);
      centres.push_back(p);
    }
  return centres;
}

// A section without expression but for isolated cells like a band's (OD 0.6), away from
// the band, to learn one cell's signal from.
struct BandSection {
  test::SectionSpec spec = test::typical_section(700, 450, 13);
  test::SyntheticSection section;
  cv::Mat image;
};
BandSection section_for_a_band() {
  BandSection out;
  out.spec.expressing_per_mm2 = 0;
  out.section = test::draw_section(out.spec);
  out.image = out.section.image.clone();
  for (const Vec2& p : grid_in_tissue(out.section, 24, 10))
    if (std::abs(band_radius(out.image, p) - 0.5 * (kBandInner + kBandOuter)) > 20)
      stamp(out.image, p, 1.5, 0.6, out.spec.cell_absorption);
  return out;
}

TEST(Cells, DenseLayerIsCountedFromItsIntegratedSignalButItsTintIsNot) {
  const BandSection b = section_for_a_band();
  const auto& spec = b.spec;
  const auto& section = b.section;
  const cv::Mat& base = b.image;
  const ImageAnalysis plain = analyze_image(base);

  cv::Mat tinted = base.clone();
  const auto band = stamp_dense_band(tinted, section, [](const Vec2&) { return 0.12; }, spec.tissue_absorption);
  const ImageAnalysis with_tint = analyze_image(tinted);
  cv::Mat stained = base.clone();
  stamp_dense_band(stained, section, [](const Vec2&) { return 0.6; }, spec.cell_absorption);
  const ImageAnalysis with_stain = analyze_image(stained);

  const auto extra = [&](const ImageAnalysis& a) {
    return static_cast<long>(a.cells.cells.size()) - static_cast<long>(plain.cells.cells.size());
  };
  std::printf("band of %zu packed cells: tinted adds %ld cells, stained adds %ld (%d estimated)\n",
              band.size(), extra(with_tint), extra(with_stain), with_stain.cells.estimated_cells);
  ASSERT_GT(band.size(), 500u);
  EXPECT_LE(std::abs(extra(with_tint)), 0.02 * band.size());
  EXPECT_NEAR(extra(with_stain), static_cast<double>(band.size()), 0.2 * band.size());
  EXPECT_GT(with_stain.cells.estimated_cells, 0.2 * band.size());
  for (const Cell& c : with_stain.cells.cells)
    if (c.estimated) {
      EXPECT_GE(band_radius(stained, c.position), kBandInner - 4) << "estimated inside the band";
      EXPECT_LE(band_radius(stained, c.position), kBandOuter + 4) << "estimated inside the band";
    }
}

// One dense band, stained strongly on the image's left half and faintly on its right: the
// cells placed in it take the level of the peaks near them, not one level for the band.
TEST(Cells, CellsPlacedInADenseAreaTakeTheLevelOfTheirNearestPeak) {
  BandSection b = section_for_a_band();
  cv::Mat& image = b.image;
  const auto& section = b.section;
  const auto& spec = b.spec;
  const double middle = image.cols / 2.0;
  stamp_dense_band(image, section, [&](const Vec2& p) { return p.x() < middle ? 0.8 : 0.3; }, spec.cell_absorption);
  const ImageAnalysis a = analyze_image(image);
  std::array<int, 2> estimated{}, high{};
  for (const Cell& c : a.cells.cells)
    if (c.estimated && std::abs(c.position.x() - middle) > 20) {
      const int side = c.position.x() < middle ? 0 : 1;
      ++estimated[side];
      high[side] += c.level == CellLevel::high;
    }
  std::printf("placed cells: %d on the dark side (%d high), %d on the pale side (%d high)\n", estimated[0], high[0],
              estimated[1], high[1]);
  ASSERT_GT(estimated[0], 30);
  ASSERT_GT(estimated[1], 30);
  EXPECT_GT(high[0], 0.8 * estimated[0]);
  EXPECT_LT(high[1], 0.2 * estimated[1]);
}

TEST(Cells, EdgeShadingAndOpaqueInkAreNotCells) {
  auto spec = test::typical_section(700, 450, 14);
  spec.expressing_per_mm2 = 300;
  const auto section = test::draw_section(spec);
  const ImageAnalysis plain = analyze_image(section.image);
  cv::Mat image = section.image.clone();
  // A dark rim 2 px wide just inside every edge of the tissue (outline and ventricle).
  cv::Mat inner, rim;
  cv::erode(section.tissue_mask, inner, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  rim = section.tissue_mask & ~inner;
  image.setTo(cv::Scalar(150, 140, 150), rim);
  // Black ink blots on the tissue.
  const auto blots = grid_in_tissue(section, 90, 30);
  for (const Vec2& p : blots) stamp(image, p, 5, 2.2, {1, 1, 1});
  const ImageAnalysis shaded = analyze_image(image);
  const long extra =
      static_cast<long>(shaded.cells.cells.size()) - static_cast<long>(plain.cells.cells.size());
  std::printf("rim of %d px and %zu ink blots add %ld cells\n", cv::countNonZero(rim), blots.size(),
              extra);
  ASSERT_GT(blots.size(), 5u);
  EXPECT_LE(extra, 5);
}

TEST(Cells, FaintCellPressedAgainstADarkOneIsFound) {
  auto spec = test::typical_section(700, 450, 10);
  spec.expressing_per_mm2 = 0;
  const auto section = test::draw_section(spec);
  cv::Mat image = section.image.clone();
  std::vector<test::TrueCell> faint;
  for (const Vec2& p : grid_in_tissue(section, 16, 10)) {
    stamp(image, p, 1.7, 1.1, spec.cell_absorption);  // high
    const Vec2 beside = p + Vec2(3.4, 0.8);           // touching: 3.5 px apart, 3.4 px wide
    stamp(image, beside, 1.7, 0.33, spec.cell_absorption);  // low
    faint.push_back({beside, CellLevel::low, 0.33});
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
