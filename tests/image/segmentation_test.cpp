#include "geneatlas/image/segmentation.h"

#include <gtest/gtest.h>

#include "geneatlas/image/analysis.h"
#include "synthetic_section.h"

namespace geneatlas::image {
namespace {

using test::draw_section;
using test::typical_section;

ImageAnalysis analyze(const test::SyntheticSection& section) {
  AnalysisOptions options;
  options.pixel_size_um = section.spec.pixel_size_um;
  return analyze_image(section.image, options);
}

TEST(Segmentation, TypicalSectionMatchesTruth) {
  const auto section = draw_section(typical_section());
  const ImageAnalysis a = analyze(section);
  const Segmentation& s = a.segmentation;
  EXPECT_TRUE(s.quality.ok()) << (s.quality.ok() ? "" : s.quality.issues[0].reason);
  const double outline_dice = test::dice(s.mask, section.outline_mask);
  const double tissue_dice = test::dice(s.tissue, section.tissue_mask);
  std::printf("typical section: outline Dice %.4f, tissue Dice %.4f, threshold %.3f OD, tissue %.3f OD, noise %.4f\n",
              outline_dice, tissue_dice, s.threshold_od, s.tissue_od, s.background_noise_od);
  EXPECT_GE(outline_dice, 0.99);
  EXPECT_GE(tissue_dice, 0.99);
  EXPECT_EQ(s.outlines.size(), 2u) << "the detached bulb belongs to the section";
  const double px2 = section.spec.pixel_size_um * section.spec.pixel_size_um;
  EXPECT_NEAR(s.area_um2, cv::countNonZero(section.outline_mask) * px2, 0.01 * s.area_um2);
}

}  // namespace
}  // namespace geneatlas::image
