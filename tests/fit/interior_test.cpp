// The interior term (docs/fitting.md, "Interior term") on synthetic tints with a known answer.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "fit/synthetic.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/output.h"
#include "geneatlas/fit/tint.h"

namespace geneatlas::fit {
namespace {

constexpr int kNx = 12, kNy = 8, kRegions = 4;
constexpr double kShiftUm = 60;  // the internal boundary's displacement (5 px at 12 µm/px)
constexpr double kUmPerPx = 12;

// The egg atlas with its anterior/posterior boundary (grid column nx / 3) moved by dx µm,
// the outline unchanged: only the interior vertices of that column move.
atlas::Atlas displaced(double dx) {
  atlas::Atlas a = test::egg_atlas(kNx, kNy);
  const int column = kNx / 3;
  for (int j = 1; j < kNy; ++j) a.mesh.vertices(j * (kNx + 1) + column, 0) += dx;
  return a;
}

const viz::PixelMap& pose() {
  static const viz::PixelMap p = test::pose(20, kUmPerPx, false, Vec2(550, 400));
  return p;
}

// A background tint of the regions of `labels` (CV_16U, 1 + region), NaN off the tissue,
// smoothed as real boundaries are; `extra` is added where it is nonzero.
TintImage region_tint(const cv::Mat& labels, const cv::Mat& extra = {}) {
  const float tones[kRegions + 1] = {0, 0.050f, 0.080f, 0.040f, 0.065f};
  TintImage t;
  t.od = cv::Mat(labels.size(), CV_32F);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) t.od.at<float>(y, x) = tones[labels.at<std::uint16_t>(y, x)];
  if (!extra.empty()) t.od += extra;
  cv::GaussianBlur(t.od, t.od, cv::Size(), 1.5);
  t.od.setTo(std::numeric_limits<float>::quiet_NaN(), labels == 0);
  return t;
}

// Mean distance (px) of the fitted level-3 vertices of the moved curves from the curves
// where `truth` has them (point to polyline: sliding along a curve costs nothing).
double moved_curve_offset(const Fitter& fitter, const FitResult& result, const atlas::Atlas& truth) {
  const Positions fitted = fitter.level_positions(result);
  const Positions original = fitter.hierarchy().positions(test::egg_atlas(kNx, kNy).mesh.vertices, 3);
  const Positions expected = viz::to_pixels(fitter.hierarchy().positions(truth.mesh.vertices, 3), pose());
  double sum = 0;
  int n = 0;
  for (const subdiv::CreaseCurve& curve : fitter.curves()) {
    if (curve.on_outer_boundary()) continue;
    const std::vector<int> ids = subdiv::curve_vertex_ids(fitter.hierarchy(), curve, 3);
    const Positions truth_level = fitter.hierarchy().positions(truth.mesh.vertices, 3);
    if ((truth_level.row(ids[ids.size() / 2]) - original.row(ids[ids.size() / 2])).norm() < 1) continue;  // not moved
    for (int v : ids) {
      double best = 1e9;
      for (std::size_t i = 0; i + 1 < ids.size(); ++i) {
        const Vec2 a = expected.row(ids[i]).transpose(), b = expected.row(ids[i + 1]).transpose();
        const Vec2 p = fitted.row(v).transpose();
        const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
        best = std::min(best, (p - a - t * (b - a)).norm());
      }
      sum += best;
      ++n;
    }
  }
  return n > 0 ? sum / n : 0;
}

struct Case {
  atlas::Atlas atlas = test::egg_atlas(kNx, kNy);
  atlas::Atlas truth = displaced(kShiftUm);
  // The outline of the undisplaced atlas (the same as the displaced one's), the tint of
  // the displaced one.
  test::SyntheticCase synthetic = test::make_case(atlas, pose(), 0.0, cv::Size(1100, 800));
  test::SyntheticCase shifted = test::make_case(truth, pose(), 0.0, cv::Size(1100, 800));
};

// The interior term is off by default (FitOptions::interior_weight); these fits use it.
FitOptions with_interior() {
  FitOptions o;
  o.interior_weight = 2;
  return o;
}

const Case& the_case() {
  static const Case c;
  return c;
}

TEST(InteriorTerm, MovesTheInternalCurveToTheDisplacedBoundary) {
  FitImage image = the_case().synthetic.image;
  image.tint = region_tint(the_case().shifted.true_labels);
  FitOptions outline_only;
  outline_only.interior_weight = 0;
  const Fitter plain(the_case().atlas, outline_only), interior(the_case().atlas, with_interior());
  const FitResult a = plain.fit(image), b = interior.fit(image);
  const double before = moved_curve_offset(plain, a, the_case().truth), after = moved_curve_offset(interior, b, the_case().truth);
  std::printf("moved boundary: %.1f px off with the outline only, %.1f px with the interior term; %d vertices matched\n",
              before, after, b.interior.matched);
  for (const std::string& r : b.reasons) std::printf("  %s\n", r.c_str());
  EXPECT_GT(before, 3.5);  // the outline fit leaves the curve where the atlas has it
  EXPECT_LT(after, 1.5);
  EXPECT_TRUE(b.interior.used);
  EXPECT_LT(b.error, 0.015);
  EXPECT_EQ(to_json(b)["interior"]["term"], "anatomy");
}

TEST(InteriorTerm, IgnoresAStainedEdgeAwayFromTheRegionBoundaries) {
  // Expressing cells fill the posterior-bottom region's lower half: a strong edge across
  // region 1 that is no region boundary. Detected, they are masked out of the tint.
  const cv::Mat& labels = the_case().synthetic.true_labels;
  cv::Mat od(labels.size(), CV_32F);
  const float tones[kRegions + 1] = {0, 0.050f, 0.080f, 0.040f, 0.065f};
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) od.at<float>(y, x) = tones[labels.at<std::uint16_t>(y, x)];
  cv::Rect band(0, 0, 0, 0);
  std::vector<image::Cell> cells;
  cv::Mat region1 = labels == 2;
  const cv::Rect box = cv::boundingRect(region1);
  for (int y = box.y + box.height / 2; y < box.y + box.height; y += 4)
    for (int x = box.x; x < box.x + box.width; x += 4)
      if (region1.at<std::uint8_t>(y, x)) {
        cv::circle(od, cv::Point(x, y), 1, cv::Scalar(0.6), cv::FILLED);
        cells.push_back({Vec2(x, y), image::CellLevel::high, 0.5f, false});
      }
  const cv::Mat tissue = labels != 0;
  FitImage clean = the_case().synthetic.image, stained = clean;
  clean.tint = region_tint(labels);
  stained.tint = background_tint(od, tissue, cells, {}, kUmPerPx, {12, 12, 24, 0.3});
  const Fitter fitter(the_case().atlas, with_interior());
  const FitResult a = fitter.fit(clean), b = fitter.fit(stained);
  const double dice_clean = test::mean_dice(label_image(fitter, a), labels, kRegions);
  const double dice_stained = test::mean_dice(label_image(fitter, b), labels, kRegions);
  const double moved = (fitter.level_positions(a) - fitter.level_positions(b)).rowwise().norm().maxCoeff();
  std::printf("stained edge: Dice %.4f without, %.4f with; vertices moved up to %.2f px\n", dice_clean, dice_stained, moved);
  EXPECT_GT(dice_stained, dice_clean - 0.003);
  EXPECT_LT(moved, 2.0);
}

TEST(InteriorTerm, FallsBackToTheOutlineFitWithoutVisibleAnatomy) {
  FitImage image = the_case().synthetic.image;
  image.tint.od = cv::Mat(image.tissue_mask.size(), CV_32F, cv::Scalar(0.05));
  const Fitter plain([] { return test::egg_atlas(kNx, kNy); }(), [] {
    FitOptions o;
    o.interior_weight = 0;
    return o;
  }());
  const Fitter interior(the_case().atlas, with_interior());
  const FitResult a = plain.fit(image), b = interior.fit(image);
  EXPECT_FALSE(b.interior.used);
  EXPECT_NE(b.interior.note.find("no anatomy visible"), std::string::npos) << b.interior.note;
  EXPECT_EQ(to_json(b)["interior"]["term"], "outline only");
  EXPECT_LT((a.vertices - b.vertices).cwiseAbs().maxCoeff(), 1e-9);
}

}  // namespace
}  // namespace geneatlas::fit
