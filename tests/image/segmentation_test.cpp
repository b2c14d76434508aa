#include "geneatlas/image/segmentation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "geneatlas/image/analysis.h"
#include "synthetic_section.h"
#include "truth.h"

namespace geneatlas::image {
namespace {

using test::draw_section;
using test::typical_section;

std::string issues(const Segmentation& s) {
  std::string text;
  for (const auto& issue : s.quality.issues)
    text += std::string(to_string(issue.flag)) + ": " + issue.reason + "; ";
  return text;
}

void expect_matches_truth(const test::SyntheticSection& section, const char* what) {
  const Segmentation s = analyze_image(section.image).segmentation;
  const double outline_dice = test::dice(s.mask, section.outline_mask);
  const double tissue_dice = test::dice(s.tissue, section.tissue_mask);
  std::printf("%s: outline Dice %.4f, tissue Dice %.4f, threshold %.3f OD over tissue %.3f OD\n",
              what, outline_dice, tissue_dice, s.threshold_od, s.tissue_od);
  EXPECT_TRUE(s.quality.ok()) << what << ": " << issues(s);
  EXPECT_GE(outline_dice, 0.99) << what;
  EXPECT_GE(tissue_dice, 0.99) << what;
  EXPECT_EQ(s.outlines.size(), section.spec.pieces.size())
      << what << ": every piece belongs to the section";
}

TEST(Segmentation, TypicalSectionMatchesTruth) {
  const auto section = draw_section(typical_section());
  expect_matches_truth(section, "typical section");
  const Segmentation s = analyze_image(section.image).segmentation;
  const double px2 = section.spec.pixel_size_um * section.spec.pixel_size_um;
  EXPECT_NEAR(s.area_um2, cv::countNonZero(section.outline_mask) * px2, 0.01 * s.area_um2);
  EXPECT_NEAR(s.tissue_area_um2, cv::countNonZero(section.tissue_mask) * px2,
              0.01 * s.tissue_area_um2);
  EXPECT_GT(s.area_um2, s.tissue_area_um2)
      << "the ventricle is a hole in the tissue, not in the outline";
}

// Real sections fade towards their cut edges (the Prox1 section: 0.020 OD at the edge,
// 0.075 deep inside). Faint tissue faded to 30% at its outline: at half the tissue level
// the outline ran 4-8 px inside it.
TEST(Segmentation, FadedEdgeIsFoundWhereTheTissueEnds) {
  auto spec = typical_section(1000, 640, 21);
  spec.tissue_od = 0.05;
  spec.edge_fade = 0.7;
  spec.edge_fade_um = 40;
  const auto section = draw_section(spec);
  const ImageAnalysis a = analyze_image(section.image);
  const double outline_dice = test::dice(a.segmentation.mask, section.outline_mask);
  const test::BoundaryScore b = test::score_boundary(a.boundary, spec.pieces);
  std::printf("faded edge: outline Dice %.4f, boundary %.3f px (max %.2f), normals %.2f deg\n",
              outline_dice, b.mean_distance_px, b.max_distance_px, b.median_normal_error_deg);
  EXPECT_TRUE(a.segmentation.quality.ok()) << issues(a.segmentation);
  EXPECT_GE(outline_dice, 0.99);
  EXPECT_LE(b.mean_distance_px, 1.0);
  EXPECT_LE(b.median_normal_error_deg, 5.0);
}

// Expression over much of the section (a region-wide gene) makes its blocks a class of
// their own, darker than tissue: the split of the floors then falls between tissue and
// expression, and glass and tissue share the paler class. The glass is still there, smooth
// and clearly paler than the textured blocks.
TEST(Segmentation, WideExpressionLeavesTheGlassVisible) {
  auto spec = typical_section(1000, 640, 22);
  const test::Ellipse& brain = spec.pieces[0];
  spec.dark_regions = {{{brain.centre.x() - 0.35 * brain.a, brain.centre.y() + 0.2 * brain.b},
                        0.55 * brain.a, 0.6 * brain.b, 0.3},
                       {{brain.centre.x() + 0.5 * brain.a, brain.centre.y() + 0.3 * brain.b},
                        0.4 * brain.a, 0.45 * brain.b, -0.5}};
  spec.dark_region_od = 0.25;
  const auto section = draw_section(spec);
  const Segmentation s = analyze_image(section.image).segmentation;
  const double outline_dice = test::dice(s.mask, section.outline_mask);
  std::printf("wide expression: glass visible %d, outline Dice %.4f, tissue level %.3f\n",
              s.glass_visible, outline_dice, s.tissue_od);
  EXPECT_TRUE(s.glass_visible);
  EXPECT_GE(outline_dice, 0.99);
}

TEST(Segmentation, CropInsideTheSectionIsAllTissue) {
  const auto section = draw_section(typical_section());
  // A field of view inside the brain, away from the ventricle: no glass in it.
  const cv::Rect field(300, 330, 400, 140);  // 0.61 mm²
  ASSERT_EQ(cv::countNonZero(section.tissue_mask(field)), field.area());
  const Segmentation s = analyze_image(section.image(field).clone()).segmentation;
  const double share = cv::countNonZero(s.tissue) / static_cast<double>(field.area());
  std::printf("crop without glass: glass visible %d, tissue %.3f of the frame; %s\n",
              s.glass_visible, share, issues(s).c_str());
  EXPECT_FALSE(s.glass_visible);
  EXPECT_FALSE(s.quality.has(QualityFlag::no_tissue));
  EXPECT_GE(share, 0.98);
}

TEST(Segmentation, AreasAreInSquareMicrometresOfTheGivenPixelSize) {
  const auto section = draw_section(typical_section(700, 450, 12));
  AnalysisOptions fine, coarse;
  coarse.pixel_size_um = 2 * fine.pixel_size_um;
  const double a = analyze_image(section.image, fine).segmentation.area_um2;
  const double b = analyze_image(section.image, coarse).segmentation.area_um2;
  EXPECT_NEAR(b / a, 4.0, 0.04);
}

TEST(Segmentation, RobustToStainColourStrengthAndIllumination) {
  struct Variant {
    const char* name;
    void (*change)(test::SectionSpec&);
  };
  const Variant variants[] = {
      {"brown stain",
       [](test::SectionSpec& s) {
         s.tissue_absorption = {1.5, 1.0, 0.5};
       }},
      {"faint tissue",
       [](test::SectionSpec& s) {
         s.tissue_od = 0.035;
         s.texture_od = 0.006;
       }},
      {"strong tissue",
       [](test::SectionSpec& s) {
         s.tissue_od = 0.3;
         s.texture_od = 0.03;
       }},
      {"strong vignette and gradient",
       [](test::SectionSpec& s) {
         s.vignette = 0.45;
         s.gradient = 0.35;
       }},
      {"flat light, no dust",
       [](test::SectionSpec& s) {
         s.vignette = 0;
         s.gradient = 0;
         s.dust_specks = 0;
       }},
      {"noisy", [](test::SectionSpec& s) { s.noise = 6; }},
  };
  unsigned seed = 20;
  for (const Variant& v : variants) {
    auto spec = typical_section(700, 450, seed++);
    v.change(spec);
    expect_matches_truth(draw_section(spec), v.name);
  }
}

Segmentation segment(const test::SectionSpec& spec) {
  return analyze_image(draw_section(spec).image).segmentation;
}

// Air bubbles under the coverslip: a thin dark rim (2 px, grey) whose circle crosses the
// section's edge, and one on the glass beside it. Neither may add glass to the mask.
TEST(Segmentation, BubbleRimsAddNoGlass) {
  const auto spec = typical_section();
  auto section = draw_section(spec);
  const test::Ellipse& brain = spec.pieces[0];
  const cv::Point across(static_cast<int>(brain.centre.x()),
                         static_cast<int>(brain.centre.y() - brain.b * 0.95));
  const cv::Point beside(static_cast<int>(brain.centre.x() + brain.a * 0.55),
                         static_cast<int>(brain.centre.y() - brain.b * 1.25));
  cv::Mat rim = cv::Mat::zeros(section.image.size(), CV_8U);
  cv::circle(rim, across, 60, cv::Scalar(255), 2, cv::LINE_AA);
  cv::circle(rim, beside, 35, cv::Scalar(255), 2, cv::LINE_AA);
  for (int y = 0; y < rim.rows; ++y)
    for (int x = 0; x < rim.cols; ++x)
      if (const int cover = rim.at<std::uint8_t>(y, x))
        section.image.at<cv::Vec3b>(y, x) *= std::pow(10.0, -0.35 * cover / 255.0);
  const Segmentation s = analyze_image(section.image).segmentation;
  const double outline_dice = test::dice(s.mask, section.outline_mask);
  std::printf("bubble rims: outline Dice %.4f, %zu pieces kept\n", outline_dice, s.outlines.size());
  EXPECT_GE(outline_dice, 0.995);
  EXPECT_EQ(s.outlines.size(), spec.pieces.size()) << "the rim on the glass is not a piece";
  EXPECT_TRUE(s.quality.ok()) << issues(s);
}

TEST(Quality, EmptySlideHasNoTissue) {
  auto spec = typical_section(600, 400, 30);
  spec.pieces.clear();
  spec.holes.clear();
  spec.dust_specks = 60;
  const Segmentation s = segment(spec);
  EXPECT_TRUE(s.quality.has(QualityFlag::no_tissue)) << issues(s);
  EXPECT_EQ(cv::countNonZero(s.mask), 0);
  spec.dust_specks = 0;
  EXPECT_TRUE(segment(spec).quality.has(QualityFlag::no_tissue));
}

TEST(Quality, SectionCutByTheBorderIsFlagged) {
  auto spec = typical_section(600, 400, 31);
  spec.pieces = {{{120, 200}, 220, 150, 0.1}};
  spec.holes.clear();
  const Segmentation s = segment(spec);
  EXPECT_TRUE(s.quality.has(QualityFlag::touches_border)) << issues(s);
}

TEST(Quality, TwoEqualPiecesAreFlagged) {
  auto spec = typical_section(800, 400, 32);
  spec.pieces = {{{200, 200}, 150, 110, 0.2}, {{590, 200}, 140, 115, -0.1}};
  spec.holes.clear();
  const Segmentation s = segment(spec);
  EXPECT_TRUE(s.quality.has(QualityFlag::several_large_pieces)) << issues(s);
}

TEST(Quality, HeavyContaminationIsFlagged) {
  auto spec = typical_section(700, 450, 33);
  spec.contamination_blobs = 40;
  const Segmentation s = segment(spec);
  EXPECT_TRUE(s.quality.has(QualityFlag::heavy_contamination)) << issues(s);
  // The contamination stays out of the mask.
  EXPECT_GE(test::dice(s.mask, draw_section(spec).outline_mask), 0.99);
}

TEST(Quality, IrregularOutlineIsFlagged) {
  auto spec = typical_section(700, 450, 34);
  // A crescent: the section with a large bite out of one side.
  spec.pieces = {{{350, 225}, 250, 170, 0}};
  spec.holes = {{{350, 120}, 200, 130, 0}};
  const Segmentation s = segment(spec);
  EXPECT_TRUE(s.quality.has(QualityFlag::irregular_outline)) << issues(s);
}

TEST(Quality, HalfMissingSectionIsFlaggedAgainstItsExpectedArea) {
  auto spec = typical_section(700, 450, 35);
  const auto whole = draw_section(spec);
  const double expected_mm2 =
      cv::countNonZero(whole.outline_mask) * spec.pixel_size_um * spec.pixel_size_um * 1e-6;
  AnalysisOptions options;
  options.segmentation.expected_area_mm2 = expected_mm2;
  EXPECT_FALSE(
      analyze_image(whole.image, options).segmentation.quality.has(QualityFlag::unexpected_area));
  // Half of the brain (its right half) missing, the rest well inside the image.
  spec.pieces[0].a *= 0.5;
  spec.pieces[0].centre.x() -= spec.pieces[0].a;
  spec.holes.clear();
  const Segmentation s = analyze_image(draw_section(spec).image, options).segmentation;
  EXPECT_TRUE(s.quality.has(QualityFlag::unexpected_area)) << issues(s);
}

TEST(Quality, NormalSectionsAreNotFlagged) {
  for (unsigned seed = 40; seed < 44; ++seed) {
    const Segmentation s = segment(typical_section(700, 450, seed));
    EXPECT_TRUE(s.quality.ok()) << "seed " << seed << ": " << issues(s);
  }
}

}  // namespace
}  // namespace geneatlas::image
