#include "geneatlas/phantom/paint.h"

#include <cmath>

#include <gtest/gtest.h>

namespace geneatlas::phantom {
namespace {

// A bare slide (no tissue, flat light) with the given stamps.
cv::Mat slide_with(const std::vector<Stamp>& stamps, cv::Size size = cv::Size(64, 48)) {
  const cv::Mat labels(size, CV_16U, cv::Scalar(0)), mask(size, CV_8U, cv::Scalar(0));
  TissueLook look;
  look.tone = {0};
  look.grain = {0};
  return compose(labels, mask, look, stamps, ComposeOptions{});
}

int green(const cv::Mat& image, int x, int y) { return image.at<cv::Vec3b>(y, x)[1]; }

TEST(Compose, BareSlideIsPaperWhiteWithSensorNoise) {
  const cv::Mat image = slide_with({});
  double sum = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      EXPECT_NEAR(green(image, x, y), 248, 2.5);
      sum += green(image, x, y);
    }
  EXPECT_NEAR(sum / image.total(), 248, 0.2);  // the noise is centred
}

TEST(Compose, PrecipitateFollowsBeerLambert) {
  // Green transmits exp(-1.609 OD); a cell's centre pixel has 0.8 + 0.2 (1 - d²/r²) of its
  // peak OD at full coverage, d = 0 here (centre at a pixel centre).
  for (const double od : {0.35, 1.0, 2.5, 5.0}) {
    const cv::Mat image = slide_with({{Vec2(20.5, 20.5), 3.0, od, Stamp::Shape::kCell}});
    EXPECT_NEAR(green(image, 20, 20), 248 * std::exp(-1.609 * od), 2.5) << od;
  }
  // Overlapping stamps add their OD.
  const cv::Mat two = slide_with({{Vec2(20.5, 20.5), 3.0, 0.5, Stamp::Shape::kCell},
                                  {Vec2(20.5, 20.5), 3.0, 0.5, Stamp::Shape::kCell}});
  EXPECT_NEAR(green(two, 20, 20), 248 * std::exp(-1.609), 2.5);
}

TEST(Compose, StampsAcrossBandBoundariesAreWhole) {
  // The image is drawn in bands of rows; a cell and a contamination bump centred on a
  // band boundary (rows 7 | 8, 15 | 16 ...) must come out mirror-symmetric about it.
  for (const Stamp& s : {Stamp{Vec2(20.0, 16.0), 2.4, 1.0, Stamp::Shape::kCell},
                         Stamp{Vec2(32.0, 24.0), 14.0, 0.8, Stamp::Shape::kBump}}) {
    const cv::Mat image = slide_with({s});
    const int cx = static_cast<int>(s.centre.x()), cy = static_cast<int>(s.centre.y());
    const int reach = static_cast<int>(s.radius) + 1;
    int darkened = 0;
    for (int d = 0; d < reach; ++d)
      for (int dx = -reach; dx <= reach; ++dx) {
        const int above = green(image, cx + dx, cy - 1 - d), below = green(image, cx + dx, cy + d);
        EXPECT_NEAR(above, below, 5) << "stamp at " << s.centre.transpose() << " row offset " << d;
        darkened += below < 230;
      }
    EXPECT_GT(darkened, reach);  // the stamp is really there
  }
}

}  // namespace
}  // namespace geneatlas::phantom
