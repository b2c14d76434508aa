#include "geneatlas/fit/from_image.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "fit/synthetic.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/output.h"

namespace geneatlas::fit {
namespace {

// A plain brightfield-like picture of a synthetic case (grey tissue on a white slide),
// analysed by the image module and fitted: the whole path, with the image module's
// pixel convention (centres at integers) converted.
TEST(FitImage, AnalysedPictureFitsAsWellAsTheMask) {
  const atlas::Atlas egg = test::egg_atlas(24, 16);
  const double um_per_px = 5;
  const test::SyntheticCase c =
      test::make_case(egg, test::pose(10, um_per_px, false, Vec2(1250, 800)), 30.0, cv::Size(2500, 1600));
  cv::Mat picture(c.image.tissue_mask.size(), CV_8UC3, cv::Scalar(235, 235, 235));
  picture.setTo(cv::Scalar(150, 140, 160), c.image.tissue_mask);
  cv::Mat noise(picture.size(), CV_8UC3);
  cv::randn(noise, 0, 4);
  picture += noise;

  image::AnalysisOptions options;
  options.pixel_size_um = um_per_px;
  const FitImage input = fit_image(image::analyze_image(picture, options), FitOptions{});
  ASSERT_GT(input.boundary_points.rows(), 100);
  EXPECT_EQ(input.pixel_size_um, um_per_px);
  const Fitter fitter(egg);
  const FitResult result = fitter.fit(input);
  const double dice = test::mean_dice(label_image(fitter, result), c.true_labels, 4);
  std::printf("analysed picture: %ld boundary points, error %.4f -> %.4f, mean Dice %.4f\n",
              static_cast<long>(input.boundary_points.rows()), result.error_affine, result.error, dice);
  // Against the true mask, not only the analysed one.
  EXPECT_LT(overlap_error(fitter.outline_mask(result), c.image.tissue_mask), 0.015);
  EXPECT_GT(dice, 0.95);
  EXPECT_FALSE(result.flagged) << (result.reasons.empty() ? "" : result.reasons[0]);
}

}  // namespace
}  // namespace geneatlas::fit
