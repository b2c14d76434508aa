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
  // Green transmits 10^(-1.110 OD) (the mean stain colour); a cell's centre pixel has
  // 0.8 + 0.2 (1 - d²/r²) of its peak OD at full coverage, d = 0 here (centre at a pixel centre).
  for (const double od : {0.35, 1.0, 2.5, 5.0}) {
    const cv::Mat image = slide_with({{Vec2(20.5, 20.5), 3.0, od, Stamp::Shape::kCell}});
    EXPECT_NEAR(green(image, 20, 20), 248 * std::pow(10.0, -1.110 * od), 2.5) << od;
  }
  // Overlapping stamps add their OD.
  const cv::Mat two = slide_with({{Vec2(20.5, 20.5), 3.0, 0.5, Stamp::Shape::kCell},
                                  {Vec2(20.5, 20.5), 3.0, 0.5, Stamp::Shape::kCell}});
  EXPECT_NEAR(green(two, 20, 20), 248 * std::pow(10.0, -1.110), 2.5);
}

TEST(Compose, StainColourFollowsTheSlideHueAndTissueStampsTheTissueColour) {
  // Per channel, OD_c = colour_c x mean OD: a brown-purple slide (hue +0.088) absorbs more
  // blue and less red than a blue-purple one (-0.144); a tissue-coloured stamp uses the
  // tissue colour and only shows on tissue.
  const cv::Size size(40, 40);
  const cv::Mat labels(size, CV_16U, cv::Scalar(1)), tissue(size, CV_8U, cv::Scalar(255));
  TissueLook look;
  look.tone = {0, 1};
  look.grain = {0, 0};
  const Stamp cell{Vec2(20.5, 20.5), 3.0, 1.0, Stamp::Shape::kCell};
  ComposeOptions options;
  options.tissue_od = 0;
  for (const double hue : {-0.144, 0.088}) {
    options.stain_colour = stain_colour(hue);
    const cv::Vec3b v = compose(labels, tissue, look, {cell}, options).at<cv::Vec3b>(20, 20);
    const double paper[3] = {246, 248, 249};
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(-std::log10(v[c] / paper[c]), options.stain_colour[c], 0.03) << "hue " << hue << " channel " << c;
  }
  Stamp faint = cell;
  faint.absorber = Stamp::Absorber::kTissue;
  const cv::Vec3b v = compose(labels, tissue, look, {faint}, options).at<cv::Vec3b>(20, 20);
  EXPECT_NEAR(-std::log10(v[1] / 248.0), kTissueColour[1], 0.03);
  const cv::Mat bare(size, CV_8U, cv::Scalar(0));
  EXPECT_NEAR(compose(labels, bare, look, {faint}, options).at<cv::Vec3b>(20, 20)[1], 248, 2.5);
}

TEST(Compose, EdgeShadingFadesTheTissueTowardsItsEdge) {
  const cv::Size size(200, 60);
  const cv::Mat labels(size, CV_16U, cv::Scalar(1));
  cv::Mat tissue(size, CV_8U, cv::Scalar(0));
  tissue(cv::Rect(0, 0, 150, 60)) = 255;  // tissue left of x = 150
  TissueLook look;
  look.tone = {0, 1};
  look.grain = {0, 0};
  ComposeOptions options;
  options.tissue_od = 0.2;
  options.edge_fade = 0.5;
  options.edge_width_px = 20;
  const cv::Mat image = compose(labels, tissue, look, {}, options);
  auto od_at = [&](int x) {
    double sum = 0;
    for (int y = 20; y < 40; ++y) sum += -std::log10(image.at<cv::Vec3b>(y, x)[1] / 248.0);
    return sum / 20 / kTissueColour[1];
  };
  EXPECT_NEAR(od_at(20), 0.2, 0.01);         // 130 px in: no fade
  EXPECT_NEAR(od_at(149), 0.1, 0.02);        // at the edge: half
  EXPECT_NEAR(od_at(130), 0.2 * (1 - 0.5 * std::exp(-1.0)), 0.02);  // one width in
}

TEST(PeakFraction, SmallCellsLoseMoreOfTheirPeak) {
  const double small = peak_fraction(3, 3.3, 2), large = peak_fraction(10, 3.3, 2);
  EXPECT_GT(large, 0.85);  // a 20 µm cell keeps almost all of it (the profile is 0.8-1)
  EXPECT_LE(large, 1.0);
  EXPECT_LT(small, large - 0.1);
  EXPECT_GT(peak_fraction(6, 1.0, 2), peak_fraction(6, 4.5, 2));  // finer pixels keep more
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
