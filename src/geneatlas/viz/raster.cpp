#include "geneatlas/viz/raster.h"

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::viz {

PixelMap PixelMap::uniform(double pixel_size_um, const Vec2& origin) {
  PixelMap map;
  map.linear << 1.0 / pixel_size_um, 0.0, 0.0, -1.0 / pixel_size_um;
  map.offset = -(map.linear * origin);
  return map;
}

Positions to_pixels(const Positions& atlas_positions, const PixelMap& map) {
  Positions out(atlas_positions.rows(), 2);
  for (Eigen::Index i = 0; i < atlas_positions.rows(); ++i)
    out.row(i) = map(atlas_positions.row(i).transpose()).transpose();
  return out;
}

cv::Mat rasterize_quads(const subdiv::Level& level, const Positions& pixel_positions,
                        const std::function<int(int quad)>& value_of_quad, cv::Size size) {
  GENEATLAS_ASSERT(pixel_positions.rows() == level.num_vertices, "positions do not match the level");
  constexpr int kShift = 4;  // 1/16-pixel precision
  constexpr double kScale = 1 << kShift;
  cv::Mat labels(size, CV_16U, cv::Scalar(0));
  std::array<cv::Point, 4> corners;
  for (int q = 0; q < level.num_quads(); ++q) {
    const int value = value_of_quad(q);
    if (value == 0) continue;
    if (value < 0 || value > 65535) throw Error(fmt::format("label {} does not fit 16 bits", value));
    // Pixel (i, j) covers [i, i+1) x [j, j+1); OpenCV fills by pixel centres at integers,
    // so shift by half a pixel.
    for (int i = 0; i < 4; ++i) {
      const int v = level.quads[q][i];
      corners[i] = cv::Point(cvRound((pixel_positions(v, 0) - 0.5) * kScale),
                             cvRound((pixel_positions(v, 1) - 0.5) * kScale));
    }
    bool convex = true;
    int sign = 0;
    for (int i = 0; i < 4; ++i) {
      const cv::Point a = corners[i], b = corners[(i + 1) % 4], c = corners[(i + 2) % 4];
      const long long turn = static_cast<long long>(b.x - a.x) * (c.y - b.y) -
                             static_cast<long long>(b.y - a.y) * (c.x - b.x);
      const int s = (turn > 0) - (turn < 0);
      if (s != 0 && sign != 0 && s != sign) convex = false;
      if (s != 0) sign = s;
    }
    if (convex) {
      cv::fillConvexPoly(labels, corners.data(), 4, cv::Scalar(value), cv::LINE_8, kShift);
    } else {
      const cv::Point* polygon = corners.data();
      const int count = 4;
      cv::fillPoly(labels, &polygon, &count, 1, cv::Scalar(value), cv::LINE_8, kShift);
    }
  }
  return labels;
}

cv::Mat rasterize_regions(const subdiv::Level& level, const Positions& pixel_positions,
                          const std::vector<int>& region_ids, cv::Size size) {
  std::vector<int> label_of_quad(level.num_quads());
  for (int q = 0; q < level.num_quads(); ++q) {
    const auto it = std::find(region_ids.begin(), region_ids.end(), level.quad_regions[q]);
    if (it == region_ids.end())
      throw Error(fmt::format("quad {} has region id {}, not in the region table", q, level.quad_regions[q]));
    label_of_quad[q] = 1 + static_cast<int>(it - region_ids.begin());
  }
  return rasterize_quads(level, pixel_positions, [&](int q) { return label_of_quad[q]; }, size);
}

double dice(const cv::Mat& labels_a, const cv::Mat& labels_b, int label) {
  GENEATLAS_ASSERT(labels_a.size() == labels_b.size() && labels_a.type() == labels_b.type(),
                   "label images differ in size or type");
  const cv::Mat a = labels_a == label, b = labels_b == label;
  const double size_a = cv::countNonZero(a), size_b = cv::countNonZero(b);
  if (size_a + size_b == 0) return 1.0;
  return 2.0 * cv::countNonZero(a & b) / (size_a + size_b);
}

}  // namespace geneatlas::viz
