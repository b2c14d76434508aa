#include "geneatlas/image/cells.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "geneatlas/core/error.h"
#include "geneatlas/image/optical_density.h"

namespace geneatlas::image {

const char* to_string(CellLevel level) {
  switch (level) {
    case CellLevel::none:
      return "none";
    case CellLevel::low:
      return "low";
    case CellLevel::medium:
      return "medium";
    case CellLevel::high:
      return "high";
  }
  return "?";
}

namespace {

// Unstained tissue OD on a grid of blocks, bilinearly interpolated between block centres.
class ReferenceField {
 public:
  ReferenceField(const cv::Mat& smoothed, const cv::Mat& tissue, int block_px,
                 const CellOptions& options)
      : block_(block_px),
        cols_((smoothed.cols + block_px - 1) / block_px),
        rows_((smoothed.rows + block_px - 1) / block_px),
        values_(static_cast<std::size_t>(cols_) * rows_, 0.0f) {
    std::vector<char> valid(values_.size(), 0);
    std::vector<float> samples, block_values;
    for (int by = 0; by < rows_; ++by)
      for (int bx = 0; bx < cols_; ++bx) {
        samples.clear();
        int visited = 0;
        const int y_end = std::min(smoothed.rows, (by + 1) * block_px),
                  x_end = std::min(smoothed.cols, (bx + 1) * block_px);
        for (int y = by * block_px; y < y_end; y += 2) {
          const float* s = smoothed.ptr<float>(y);
          const std::uint8_t* t = tissue.ptr<std::uint8_t>(y);
          for (int x = bx * block_px; x < x_end; x += 2, ++visited)
            if (t[x]) samples.push_back(s[x]);
        }
        if (samples.empty() || samples.size() * 4 < static_cast<std::size_t>(visited)) continue;
        const std::size_t i = static_cast<std::size_t>(by) * cols_ + bx;
        values_[i] = static_cast<float>(quantile(samples, options.reference_quantile));
        valid[i] = 1;
        block_values.push_back(values_[i]);
      }
    global_ = quantile(block_values, 0.5);
    const auto lo = static_cast<float>(global_ - options.reference_max_deviation_od);
    const auto hi = static_cast<float>(global_ + options.reference_max_deviation_od);
    for (std::size_t i = 0; i < values_.size(); ++i)
      values_[i] = valid[i] ? std::clamp(values_[i], lo, hi) : static_cast<float>(global_);
  }

  double global() const { return global_; }
  float nearest(int x, int y) const {
    return values_[static_cast<std::size_t>(y / block_) * cols_ + x / block_];
  }
  double at(double x, double y) const {
    const double u = std::clamp(x / block_ - 0.5, 0.0, cols_ - 1.0),
                 v = std::clamp(y / block_ - 0.5, 0.0, rows_ - 1.0);
    const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
    const int u1 = std::min(u0 + 1, cols_ - 1), v1 = std::min(v0 + 1, rows_ - 1);
    const double fu = u - u0, fv = v - v0;
    const auto value = [&](int bu, int bv) {
      return values_[static_cast<std::size_t>(bv) * cols_ + bu];
    };
    return (1 - fv) * ((1 - fu) * value(u0, v0) + fu * value(u1, v0)) +
           fv * ((1 - fu) * value(u0, v1) + fu * value(u1, v1));
  }

 private:
  int block_, cols_, rows_;
  std::vector<float> values_;
  double global_ = 0;
};

// Whether (x, y) is the maximum of its (2r+1)^2 window; ties go to the first in raster order.
bool is_peak(const cv::Mat& s, int x, int y, int r) {
  const float v = s.at<float>(y, x);
  for (int dy = -r; dy <= r; ++dy) {
    const float* row = s.ptr<float>(y + dy);
    for (int dx = -r; dx <= r; ++dx) {
      if (dx == 0 && dy == 0) continue;
      const float w = row[x + dx];
      const bool earlier = dy < 0 || (dy == 0 && dx < 0);
      if (w > v || (earlier && w == v)) return false;
    }
  }
  return true;
}

// Vertex of the parabola through three samples, relative to the middle one, in [-0.5, 0.5].
double parabola_offset(float left, float middle, float right) {
  const double curvature = left - 2.0 * middle + right;
  if (curvature >= 0) return 0;
  return std::clamp(0.5 * (left - right) / curvature, -0.5, 0.5);
}

CellLevel level_of(double signal, const CellOptions& options) {
  if (signal >= options.high_od) return CellLevel::high;
  if (signal >= options.medium_od) return CellLevel::medium;
  return CellLevel::low;
}

}  // namespace

CellDetection detect_cells(const cv::Mat& flat_od, const cv::Mat& tissue, double pixel_size_um,
                           const CellOptions& options, const cv::Mat& image) {
  GENEATLAS_ASSERT(
      flat_od.type() == CV_32F && tissue.type() == CV_8U && flat_od.size() == tissue.size(),
      "flattened OD and a tissue mask of the same size expected");
  GENEATLAS_ASSERT(options.low_od <= options.medium_od && options.medium_od <= options.high_od,
                   "level thresholds must increase");
  CellDetection detection;
  if (cv::countNonZero(tissue) == 0) return detection;
  const double diameter_px = options.cell_diameter_um / pixel_size_um;
  const double sigma = std::max(0.5, 0.2 * diameter_px);
  cv::Mat smoothed;
  cv::GaussianBlur(flat_od, smoothed, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  const int block_px =
      std::max(8, static_cast<int>(std::lround(options.reference_block_um / pixel_size_um)));
  const ReferenceField reference(smoothed, tissue, block_px, options);
  detection.reference_od = reference.global();

  // Peaks are sought on the smoothed OD minus part of its surround (a difference of
  // Gaussians): the flank of a darker neighbour is a slope there, not a plateau, so a
  // fainter cell pressed against it keeps a peak of its own.
  cv::Mat peaks = smoothed;  // shares smoothed's pixels unless replaced below
  if (options.surround_weight > 0) {
    peaks = cv::Mat(smoothed.size(), CV_32F);
    const double surround_sigma = options.surround_sigma_diameters * diameter_px;
    cv::Mat surround;
    cv::GaussianBlur(smoothed, surround, cv::Size(0, 0), surround_sigma, surround_sigma,
                     cv::BORDER_REPLICATE);
    cv::addWeighted(smoothed, 1.0 + options.surround_weight, surround, -options.surround_weight,
                    0, peaks);
  }
  const int r = std::max(1, static_cast<int>(std::lround(0.3 * diameter_px)));
  // Colour of the unstained tissue: blue minus red OD, median over tissue pixels well
  // below the cell threshold.
  std::optional<ChannelOd> colour;
  double tissue_blue_minus_red = 0;
  if (!image.empty() && image.channels() == 3) {
    GENEATLAS_ASSERT(image.size() == flat_od.size(), "image and OD sizes differ");
    colour.emplace(image);
    std::vector<float> samples;
    const int stride = std::max(1, static_cast<int>(std::sqrt(flat_od.total() / 100000.0)));
    for (int y = 0; y < smoothed.rows; y += stride)
      for (int x = 0; x < smoothed.cols; x += stride)
        if (tissue.at<std::uint8_t>(y, x) &&
            smoothed.at<float>(y, x) - reference.nearest(x, y) < 0.5 * options.low_od)
          samples.push_back(static_cast<float>(colour->blue_minus_red(x, y)));
    tissue_blue_minus_red = quantile(samples, 0.5);
  }
  // A loose pre-test against the nearest block keeps the exact (interpolated) test rare.
  const auto loose = static_cast<float>(0.8 * options.low_od);
  for (int y = r; y < smoothed.rows - r; ++y) {
    const float* s = smoothed.ptr<float>(y);
    const std::uint8_t* t = tissue.ptr<std::uint8_t>(y);
    for (int x = r; x < smoothed.cols - r; ++x) {
      if (!t[x] || s[x] - reference.nearest(x, y) < loose || !is_peak(peaks, x, y, r)) continue;
      const double px = x + parabola_offset(s[x - 1], s[x], s[x + 1]);
      const double py =
          y + parabola_offset(smoothed.at<float>(y - 1, x), s[x], smoothed.at<float>(y + 1, x));
      const double signal = s[x] - reference.at(px, py);
      if (signal < options.low_od) continue;
      if (colour && colour->blue_minus_red(x, y, r) - tissue_blue_minus_red >
                        -options.min_red_excess * signal)
        continue;
      detection.cells.push_back(
          {Vec2(px, py), level_of(signal, options), static_cast<float>(signal)});
    }
  }
  return detection;
}

double estimate_none_cells(double tissue_area_um2, int expressing_cells, double density_per_mm2) {
  return std::max(0.0, density_per_mm2 * tissue_area_um2 * 1e-6 - expressing_cells);
}

CellCounter::CellCounter(const cv::Mat& tissue, const std::vector<Cell>& cells,
                         double pixel_size_um, double density_per_mm2)
    : tissue_(tissue.clone()),
      cells_(cells),
      pixel_size_um_(pixel_size_um),
      density_per_mm2_(density_per_mm2) {
  GENEATLAS_ASSERT(tissue.type() == CV_8U, "tissue mask must be CV_8U");
  buckets_x_ = std::max(1, (tissue.cols + bucket_px_ - 1) / bucket_px_);
  buckets_y_ = std::max(1, (tissue.rows + bucket_px_ - 1) / bucket_px_);
  buckets_.resize(static_cast<std::size_t>(buckets_x_) * buckets_y_);
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    const int bx =
        std::clamp(static_cast<int>(cells_[i].position.x() / bucket_px_), 0, buckets_x_ - 1);
    const int by =
        std::clamp(static_cast<int>(cells_[i].position.y() / bucket_px_), 0, buckets_y_ - 1);
    buckets_[static_cast<std::size_t>(by) * buckets_x_ + bx].push_back(static_cast<int>(i));
  }
}

namespace {

bool inside_polygon(const Positions& polygon, const Vec2& p) {
  bool inside = false;
  for (Eigen::Index i = 0, j = polygon.rows() - 1; i < polygon.rows(); j = i++) {
    const double xi = polygon(i, 0), yi = polygon(i, 1), xj = polygon(j, 0), yj = polygon(j, 1);
    if ((yi > p.y()) != (yj > p.y()) && p.x() < (xj - xi) * (p.y() - yi) / (yj - yi) + xi)
      inside = !inside;
  }
  return inside;
}

cv::Rect polygon_bounds(const Positions& polygon, const cv::Size& size) {
  const int x0 = std::max(0, static_cast<int>(std::floor(polygon.col(0).minCoeff())));
  const int y0 = std::max(0, static_cast<int>(std::floor(polygon.col(1).minCoeff())));
  const int x1 = std::min(size.width - 1, static_cast<int>(std::ceil(polygon.col(0).maxCoeff())));
  const int y1 = std::min(size.height - 1, static_cast<int>(std::ceil(polygon.col(1).maxCoeff())));
  if (x1 < x0 || y1 < y0) return {};
  return {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
}

}  // namespace

double CellCounter::tissue_area_um2(const Positions& polygon) const {
  GENEATLAS_ASSERT(polygon.rows() >= 3, "a polygon needs three vertices");
  const cv::Rect box = polygon_bounds(polygon, tissue_.size());
  if (box.area() == 0) return 0;
  // Scanlines through pixel centres with inside_polygon's crossing rule, so that a pixel
  // counts exactly when its centre is inside: on row y the inside spans are [x1, x2),
  // [x3, x4), ... between the sorted crossings.
  long pixels = 0;
  std::vector<double> crossings;
  for (int y = box.y; y < box.y + box.height; ++y) {
    crossings.clear();
    for (Eigen::Index i = 0, j = polygon.rows() - 1; i < polygon.rows(); j = i++) {
      const double xi = polygon(i, 0), yi = polygon(i, 1), xj = polygon(j, 0), yj = polygon(j, 1);
      if ((yi > y) != (yj > y)) crossings.push_back((xj - xi) * (y - yi) / (yj - yi) + xi);
    }
    std::sort(crossings.begin(), crossings.end());
    const std::uint8_t* row = tissue_.ptr<std::uint8_t>(y);
    for (std::size_t k = 0; k + 1 < crossings.size(); k += 2) {
      const int x_begin = std::max(0, static_cast<int>(std::ceil(crossings[k])));
      const int x_end = std::min(tissue_.cols, static_cast<int>(std::ceil(crossings[k + 1])));
      for (int x = x_begin; x < x_end; ++x) pixels += row[x] != 0;
    }
  }
  return pixels * pixel_size_um_ * pixel_size_um_;
}

LevelCounts CellCounter::count(const Positions& polygon) const {
  LevelCounts counts{0, 0, 0, 0};
  const cv::Rect box = polygon_bounds(polygon, tissue_.size());
  if (box.area() > 0) {
    for (int by = box.y / bucket_px_; by <= (box.y + box.height - 1) / bucket_px_; ++by)
      for (int bx = box.x / bucket_px_; bx <= (box.x + box.width - 1) / bucket_px_; ++bx)
        for (int i : buckets_[static_cast<std::size_t>(by) * buckets_x_ + bx])
          if (inside_polygon(polygon, cells_[i].position))
            ++counts[static_cast<int>(cells_[i].level)];
  }
  const long expressing = counts[1] + counts[2] + counts[3];
  counts[0] = std::lround(estimate_none_cells(tissue_area_um2(polygon),
                                              static_cast<int>(expressing), density_per_mm2_));
  return counts;
}

}  // namespace geneatlas::image
