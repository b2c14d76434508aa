#include "phantom_score.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <utility>

namespace geneatlas::image::test {
namespace {

// The mask with the holes inside its outer contours filled.
cv::Mat filled(const cv::Mat& mask) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  cv::Mat out = cv::Mat::zeros(mask.size(), CV_8U);
  cv::drawContours(out, contours, -1, cv::Scalar(255), cv::FILLED);
  return out;
}

double segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

// Exact distance from `p` (phantom frame) to the union-of-squares boundary of `mask`,
// searched among the pixel edges within `window` px; beyond that, the pixel distance map.
double boundary_distance(const Vec2& p, const cv::Mat& mask, const cv::Mat& far_distance) {
  constexpr int window = 4;
  const int ci = static_cast<int>(std::floor(p.x())), cj = static_cast<int>(std::floor(p.y()));
  const auto inside = [&](int i, int j) {
    return i >= 0 && j >= 0 && i < mask.cols && j < mask.rows && mask.at<std::uint8_t>(j, i) != 0;
  };
  double best = 1e18;
  for (int j = cj - window; j <= cj + window; ++j)
    for (int i = ci - window; i <= ci + window; ++i) {
      const bool in = inside(i, j);
      if (in != inside(i + 1, j))
        best = std::min(best, segment_distance(p, Vec2(i + 1, j), Vec2(i + 1, j + 1)));
      if (in != inside(i, j + 1))
        best = std::min(best, segment_distance(p, Vec2(i, j + 1), Vec2(i + 1, j + 1)));
    }
  if (best <= window) return best;
  const int x = std::clamp(ci, 0, mask.cols - 1), y = std::clamp(cj, 0, mask.rows - 1);
  return std::max<double>(window, far_distance.at<float>(y, x));
}

BoundaryScore score_boundary_on_mask(const BoundaryPoints& points, const cv::Mat& true_filled) {
  // Pixels of the true edge (inside pixels with an outside 4-neighbour) are 0 in the map.
  cv::Mat eroded;
  cv::erode(true_filled, eroded, cv::getStructuringElement(cv::MORPH_CROSS, {3, 3}));
  cv::Mat not_edge = (true_filled == eroded);
  cv::Mat far_distance;
  cv::distanceTransform(not_edge, far_distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  // Outward normal of the true outline: minus the gradient of the blurred mask.
  cv::Mat smooth, gx, gy;
  true_filled.convertTo(smooth, CV_32F, 1.0 / 255);
  cv::GaussianBlur(smooth, smooth, {0, 0}, 4.0);
  cv::Sobel(smooth, gx, CV_32F, 1, 0);
  cv::Sobel(smooth, gy, CV_32F, 0, 1);

  std::vector<double> distances, errors;
  for (int k = 0; k < points.size(); ++k) {
    const Vec2 p = points.points.row(k).transpose();
    const double d = boundary_distance(p + Vec2(0.5, 0.5), true_filled, far_distance);
    distances.push_back(d);
    // Image-frame integer (x, y) is the centre of phantom pixel (x, y).
    const int x = std::clamp(static_cast<int>(std::lround(p.x())), 0, smooth.cols - 1);
    const int y = std::clamp(static_cast<int>(std::lround(p.y())), 0, smooth.rows - 1);
    const Vec2 outward(-gx.at<float>(y, x), -gy.at<float>(y, x));
    if (outward.norm() < 1e-6) {
      errors.push_back(180);  // far from the true outline: no normal there, count it as wrong
      continue;
    }
    const double cosine =
        std::clamp(outward.normalized().dot(points.normals.row(k).transpose()), -1.0, 1.0);
    errors.push_back(std::acos(cosine) * 180 / std::numbers::pi);
  }
  return summarize_boundary(distances, std::move(errors));
}

}  // namespace

PhantomScore score_phantom(const ImageAnalysis& analysis, const phantom::Phantom& phantom,
                           double match_radius_px) {
  PhantomScore score;
  const cv::Mat true_filled = filled(phantom.mask);
  score.tissue_dice = dice(analysis.segmentation.tissue, phantom.mask);
  score.outline_dice = dice(analysis.segmentation.mask, true_filled);
  score.boundary = score_boundary_on_mask(analysis.boundary, true_filled);
  std::vector<TrueCell> expressing;
  for (const phantom::Cell& c : phantom.truth.cells)
    if (c.level != phantom::ExpressionLevel::kNone)
      expressing.push_back({c.pixel - Vec2(0.5, 0.5), static_cast<CellLevel>(c.level), 0});
  score.cells = score_cells(analysis.cells.cells, expressing, match_radius_px);
  score.flagged = !analysis.segmentation.quality.ok();
  return score;
}

}  // namespace geneatlas::image::test
