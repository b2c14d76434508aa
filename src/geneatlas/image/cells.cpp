#include "geneatlas/image/cells.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <tuple>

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

// Unstained tissue OD: a quantile of the tissue's smoothed OD in a square window around
// each node of a coarse grid, bilinear between the nodes. Nodes whose window holds too
// little tissue take the median of the others.
class ReferenceField {
 public:
  ReferenceField(const cv::Mat& smoothed, const cv::Mat& tissue, double pixel_size_um,
                 const CellOptions& options)
      : step_(std::max(2, static_cast<int>(std::lround(options.reference_step_um / pixel_size_um)))),
        cols_(smoothed.cols / step_ + 1),
        rows_(smoothed.rows / step_ + 1),
        values_(static_cast<std::size_t>(cols_) * rows_, 0.0f) {
    const int half = std::max(step_, static_cast<int>(std::lround(
                                         0.5 * options.reference_window_um / pixel_size_um)));
    // About 16 x 16 samples per window whatever the pixel size.
    const int stride = std::max(1, (2 * half + 1 + 15) / 16);
    std::vector<char> valid(values_.size(), 0);
    std::vector<float> samples, node_values;
    for (int gy = 0; gy < rows_; ++gy)
      for (int gx = 0; gx < cols_; ++gx) {
        samples.clear();
        int visited = 0;
        const int cx = gx * step_, cy = gy * step_;
        for (int y = std::max(0, cy - half); y <= std::min(smoothed.rows - 1, cy + half);
             y += stride) {
          const float* s = smoothed.ptr<float>(y);
          const std::uint8_t* t = tissue.ptr<std::uint8_t>(y);
          for (int x = std::max(0, cx - half); x <= std::min(smoothed.cols - 1, cx + half);
               x += stride, ++visited)
            if (t[x]) samples.push_back(s[x]);
        }
        if (samples.size() * 10 < static_cast<std::size_t>(visited) || samples.size() < 8) continue;
        const std::size_t i = static_cast<std::size_t>(gy) * cols_ + gx;
        values_[i] = static_cast<float>(quantile(samples, options.reference_quantile));
        valid[i] = 1;
        node_values.push_back(values_[i]);
      }
    global_ = quantile(node_values, 0.5);
    for (std::size_t i = 0; i < values_.size(); ++i)
      if (!valid[i]) values_[i] = static_cast<float>(global_);
  }

  double global() const { return global_; }
  double at(double x, double y) const {
    const double u = std::clamp(x / step_, 0.0, cols_ - 1.0),
                 v = std::clamp(y / step_, 0.0, rows_ - 1.0);
    const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
    const int u1 = std::min(u0 + 1, cols_ - 1), v1 = std::min(v0 + 1, rows_ - 1);
    const double fu = u - u0, fv = v - v0;
    const auto value = [&](int bu, int bv) {
      return values_[static_cast<std::size_t>(bv) * cols_ + bu];
    };
    return (1 - fv) * ((1 - fu) * value(u0, v0) + fu * value(u1, v0)) +
           fv * ((1 - fu) * value(u0, v1) + fu * value(u1, v1));
  }
  // `field` minus the reference at every pixel (CV_32F), row by row: the nodes of a row
  // interpolated between two grid rows, then linearly along it (a full-size image of the
  // reference would cost a buffer and a pass).
  cv::Mat subtracted_from(const cv::Mat& field) const {
    cv::Mat out(field.size(), CV_32F);
    std::vector<float> nodes(static_cast<std::size_t>(cols_) + 1);
    for (int y = 0; y < field.rows; ++y) {
      const double v = std::min(static_cast<double>(y) / step_, rows_ - 1.0);
      const int v0 = static_cast<int>(v), v1 = std::min(v0 + 1, rows_ - 1);
      const auto fv = static_cast<float>(v - v0);
      const float* g0 = values_.data() + static_cast<std::size_t>(v0) * cols_;
      const float* g1 = values_.data() + static_cast<std::size_t>(v1) * cols_;
      for (int k = 0; k < cols_; ++k) nodes[k] = g0[k] + fv * (g1[k] - g0[k]);
      nodes[cols_] = nodes[cols_ - 1];  // beyond the last node the field stays flat
      const float* in = field.ptr<float>(y);
      float* o = out.ptr<float>(y);
      for (int x = 0; x < field.cols; ++x) {
        const int k = std::min(x / step_, cols_ - 1);
        const float fu = std::min(1.0f, static_cast<float>(x - k * step_) / step_);
        o[x] = in[x] - (nodes[k] + fu * (nodes[k + 1] - nodes[k]));
      }
    }
    return out;
  }

 private:
  int step_, cols_, rows_;
  std::vector<float> values_;
  double global_ = 0;
};

// Whether (x, y) is the maximum of its (2r+1)^2 window of (1 + w) s - w g (s smoothed, g
// its surround, whose row 0 is row g_row0 of s; the difference of Gaussians is formed on
// the fly); ties go to the first in raster order.
bool is_peak(const cv::Mat& s, const cv::Mat& g, int g_row0, float w, int x, int y, int r) {
  const auto at = [&](int xx, int yy) {
    return (1 + w) * s.ptr<float>(yy)[xx] - w * g.ptr<float>(yy - g_row0)[xx];
  };
  const float v = at(x, y);
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx) {
      if (dx == 0 && dy == 0) continue;
      const float u = at(x + dx, y + dy);
      const bool earlier = dy < 0 || (dy == 0 && dx < 0);
      if (u > v || (earlier && u == v)) return false;
    }
  return true;
}

// Vertex of the parabola through three samples, relative to the middle one, in [-0.5, 0.5].
double parabola_offset(float left, float middle, float right) {
  const double curvature = left - 2.0 * middle + right;
  if (curvature >= 0) return 0;
  return std::clamp(0.5 * (left - right) / curvature, -0.5, 0.5);
}

// How much the parabola through three samples rises from the middle one at offset t.
double parabola_rise(float left, float middle, float right, double t) {
  return t * 0.5 * (right - left) + 0.5 * t * t * (left - 2.0 * middle + right);
}

CellLevel level_of(double signal, const CellOptions& options) {
  if (signal >= options.high_od) return CellLevel::high;
  if (signal >= options.medium_od) return CellLevel::medium;
  return CellLevel::low;
}

double degrees_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double norms = a.norm() * b.norm();
  if (norms <= 0) return 180;
  return std::acos(std::clamp(a.dot(b) / norms, -1.0, 1.0)) * 180 / M_PI;
}

struct Candidate {
  Vec2 position;
  int x, y;
  double signal;
  Eigen::Vector3d colour = Eigen::Vector3d::Zero();  // OD added to the unstained tissue, B G R
};

// The stain's colour: the component-wise median of the unit colours of the strongest
// candidates (the high ones, or the strongest fifth when fewer), and the colour test's
// limit on this image. Zero when there are too few.
std::pair<Eigen::Vector3d, double> learn_stain(const std::vector<Candidate>& candidates,
                                               const CellOptions& options) {
  std::vector<const Candidate*> strong;
  for (const Candidate& c : candidates)
    if (c.signal >= options.high_od && c.colour.norm() > 0) strong.push_back(&c);
  if (static_cast<int>(strong.size()) < options.min_cells_for_colour) {
    strong.clear();
    for (const Candidate& c : candidates)
      if (c.colour.norm() > 0) strong.push_back(&c);
    std::sort(strong.begin(), strong.end(),
              [](const Candidate* a, const Candidate* b) { return a->signal > b->signal; });
    strong.resize(std::min(strong.size(), std::max<std::size_t>(options.min_cells_for_colour,
                                                                strong.size() / 5)));
  }
  if (static_cast<int>(strong.size()) < options.min_cells_for_colour) return {{0, 0, 0}, 0};
  Eigen::Vector3d stain;
  std::vector<float> channel(strong.size());
  for (int c = 0; c < 3; ++c) {
    for (std::size_t i = 0; i < strong.size(); ++i)
      channel[i] = static_cast<float>(strong[i]->colour[c] / strong[i]->colour.norm());
    stain[c] = quantile(channel, 0.5);
  }
  if (stain.norm() <= 0) return {{0, 0, 0}, 0};
  stain.normalize();
  std::vector<float> deviations;
  for (const Candidate* c : strong)
    deviations.push_back(static_cast<float>(degrees_between(c->colour, stain)));
  return {stain, std::max(options.stain_angle_deg, 2.5 * quantile(deviations, 0.5))};
}

// Pixels within `distance_px` of non-tissue (outline, holes, tears), CV_8U 255. The image
// border is not an edge of the tissue (erosion treats outside the image as tissue).
cv::Mat edge_band(const cv::Mat& tissue, double distance_px) {
  const int radius = std::max(1, static_cast<int>(std::lround(distance_px)));
  cv::Mat inside = tissue != 0, core;
  cv::erode(inside, core, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * radius + 1, 2 * radius + 1}));
  return inside & ~core;
}

// Per pixel of `box` (row-major), the level of the nearest of `peaks` (which lie in it):
// OpenCV's distance transform labels every pixel with its nearest zero pixel.
std::vector<CellLevel> nearest_peak_levels(const std::vector<Cell>& peaks, const cv::Rect& box) {
  cv::Mat seeds(box.size(), CV_8U, cv::Scalar(255)), distance, nearest;
  const auto pixel_of = [&](const Cell& c) {
    return cv::Point(std::clamp(static_cast<int>(std::lround(c.position.x())) - box.x, 0, box.width - 1),
                     std::clamp(static_cast<int>(std::lround(c.position.y())) - box.y, 0, box.height - 1));
  };
  for (const Cell& c : peaks) seeds.at<std::uint8_t>(pixel_of(c)) = 0;
  cv::distanceTransform(seeds, distance, nearest, cv::DIST_L2, cv::DIST_MASK_5, cv::DIST_LABEL_PIXEL);
  std::vector<CellLevel> level_of_label(static_cast<std::size_t>(box.area()) + 1, CellLevel::low);
  for (const Cell& c : peaks) level_of_label[static_cast<std::size_t>(nearest.at<int>(pixel_of(c)))] = c.level;
  std::vector<CellLevel> out(static_cast<std::size_t>(box.area()));
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x)
      out[static_cast<std::size_t>(y) * box.width + x] = level_of_label[static_cast<std::size_t>(nearest.at<int>(y, x))];
  return out;
}

// Adds estimated cells to the dense areas: connected areas of signal >= low_od of at least
// dense_min_cells cell areas. Each holds round(integrated signal / one isolated cell's)
// cells, at most one per cell area; the detected peaks inside count toward it and the rest
// are placed on its pixels in order of signal, spread over the whole range. Each takes the
// level of the detected peak nearest to it (the cells' centres: the area's pixels include
// the gaps between them); one cell's integrated signal is that of the isolated cells at the
// level of the area's median peak.
void estimate_dense_areas(const cv::Mat& signal, const cv::Mat& allowed, double diameter_px,
                          const std::vector<Vec2>& off_colour, const CellOptions& options,
                          CellDetection& detection) {
  cv::Mat above = (signal >= options.low_od) & allowed, labels, stats, centroids;
  const int count = cv::connectedComponentsWithStats(above, labels, stats, centroids, 8, CV_32S);
  if (count <= 1) return;
  const double cell_area_px = std::max(1.0, M_PI * 0.25 * diameter_px * diameter_px);
  const auto label_at = [&](const Vec2& p) {
    return labels.at<int>(std::clamp(static_cast<int>(std::lround(p.y())), 0, labels.rows - 1),
                          std::clamp(static_cast<int>(std::lround(p.x())), 0, labels.cols - 1));
  };
  std::vector<int> peaks(count, 0), rejected(count, 0);
  std::vector<std::vector<Cell>> detected(count);  // the detected (not estimated) peaks of each area
  for (const Cell& c : detection.cells) {
    const int label = label_at(c.position);
    ++peaks[label];
    if (!c.estimated) detected[label].push_back(c);
  }
  for (const Vec2& p : off_colour) ++rejected[label_at(p)];
  // One cell's integrated signal: over a disc of one diameter's radius around each peak
  // that is alone in its area, so that its flanks below low_od count as in a dense area.
  const int reach = std::max(1, static_cast<int>(std::lround(diameter_px)));
  // Per level (index CellLevel), and all together (index 0).
  std::array<std::vector<float>, 4> singles;
  for (const Cell& c : detection.cells) {
    const int cx = std::clamp(static_cast<int>(std::lround(c.position.x())), 0, signal.cols - 1),
              cy = std::clamp(static_cast<int>(std::lround(c.position.y())), 0, signal.rows - 1);
    if (peaks[labels.at<int>(cy, cx)] != 1) continue;
    double sum = 0;
    for (int y = std::max(0, cy - reach); y <= std::min(signal.rows - 1, cy + reach); ++y)
      for (int x = std::max(0, cx - reach); x <= std::min(signal.cols - 1, cx + reach); ++x)
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= reach * reach)
          sum += std::max(0.0f, signal.at<float>(y, x));
    singles[0].push_back(static_cast<float>(sum));
    singles[static_cast<int>(c.level)].push_back(static_cast<float>(sum));
  }
  constexpr std::size_t kMinSingles = 5;  // fewer: nothing to learn one cell's signal from
  if (singles[0].size() < kMinSingles) return;
  std::array<double, 4> unit;
  for (int level = 0; level < 4; ++level)
    unit[level] = singles[level].size() >= kMinSingles
                      ? std::max(quantile(singles[level], 0.5), options.low_od * cell_area_px)
                      : 0.0;
  detection.cell_integrated_od = unit[0];
  const cv::Mat disc =
      cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * (reach / 2) + 1, 2 * (reach / 2) + 1});
  for (int label = 1; label < count; ++label) {
    const int area = stats.at<int>(label, cv::CC_STAT_AREA);
    if (area < options.dense_min_cells * cell_area_px || peaks[label] < 2 ||
        rejected[label] > peaks[label])
      continue;
    const cv::Rect box(stats.at<int>(label, cv::CC_STAT_LEFT), stats.at<int>(label, cv::CC_STAT_TOP),
                       stats.at<int>(label, cv::CC_STAT_WIDTH),
                       stats.at<int>(label, cv::CC_STAT_HEIGHT));
    const cv::Rect grown = (box + cv::Size(2 * reach, 2 * reach) - cv::Point(reach, reach)) &
                           cv::Rect(0, 0, signal.cols, signal.rows);
    cv::Mat member = labels(grown) == label, flank;
    cv::dilate(member, flank, disc);
    double integrated = 0;
    std::vector<std::pair<float, cv::Point>> pixels;
    for (int y = 0; y < grown.height; ++y)
      for (int x = 0; x < grown.width; ++x) {
        const float s = signal.at<float>(grown.y + y, grown.x + x);
        if (flank.at<std::uint8_t>(y, x)) integrated += std::max(0.0f, s);
        if (member.at<std::uint8_t>(y, x)) pixels.push_back({s, {grown.x + x, grown.y + y}});
      }
    if (detection.dense_areas.empty()) detection.dense_areas = cv::Mat::zeros(signal.size(), CV_8U);
    detection.dense_areas(grown).setTo(255, member);
    std::vector<float> peak_signals;
    for (const Cell& c : detected[label]) peak_signals.push_back(c.signal_od);
    const CellLevel level = level_of(quantile(peak_signals, 0.5), options);
    // One cell of the area's level, measured on the isolated cells of that level (dense
    // areas are mostly strongly expressing; a high cell holds more signal than the
    // image's typical isolated cell).
    const double cell_od = unit[static_cast<int>(level)] > 0 ? unit[static_cast<int>(level)] : unit[0];
    const long cells =
        std::min(std::lround(integrated / cell_od), static_cast<long>(area / cell_area_px));
    const long missing = cells - peaks[label];
    if (missing <= 0) continue;
    std::sort(pixels.begin(), pixels.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    // Each placed cell takes the level of the detected peak nearest to it (the local OD
    // of the cells themselves: a layer whose stain fades along it keeps the gradient).
    const std::vector<CellLevel> nearest = nearest_peak_levels(detected[label], grown);
    for (long k = 0; k < missing; ++k) {
      const auto& [s, p] = pixels[static_cast<std::size_t>(
          (k + 0.5) * static_cast<double>(pixels.size()) / static_cast<double>(missing))];
      const CellLevel local = nearest[static_cast<std::size_t>(p.y - grown.y) * grown.width + (p.x - grown.x)];
      detection.cells.push_back({Vec2(p.x, p.y), local, s, true});
    }
    detection.estimated_cells += static_cast<int>(missing);
  }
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
  // Opaque material (ink, black debris) and its surroundings are never stain.
  cv::Mat allowed = (tissue != 0) & (smoothed <= options.max_stain_od);
  cv::erode(allowed, allowed,
            cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                      {2 * static_cast<int>(std::ceil(diameter_px)) + 1,
                                       2 * static_cast<int>(std::ceil(diameter_px)) + 1}));
  allowed |= (tissue != 0) & (smoothed <= 0.5 * options.max_stain_od);
  const ReferenceField reference(smoothed, tissue, pixel_size_um, options);
  detection.reference_od = reference.global();
  const cv::Mat edges = edge_band(tissue, options.edge_band_um / pixel_size_um);

  // Peaks are sought on the smoothed OD minus part of its surround (a difference of
  // Gaussians): the flank of a darker neighbour is a slope there, not a plateau, so a
  // fainter cell pressed against it keeps a peak of its own. The surround is blurred in
  // strips of rows into one small reused buffer.
  const double surround_sigma = options.surround_sigma_diameters * diameter_px;
  const auto surround_weight = static_cast<float>(options.surround_weight);
  const int r = std::max(1, static_cast<int>(std::lround(0.3 * diameter_px)));
  std::optional<ChannelOd> colour;
  Eigen::Vector3d unstained = Eigen::Vector3d::Zero();  // OD of unstained tissue, B G R
  if (!image.empty() && image.channels() == 3) {
    GENEATLAS_ASSERT(image.size() == flat_od.size(), "image and OD sizes differ");
    colour.emplace(image);
    std::array<std::vector<float>, 3> samples;
    const int stride = std::max(1, static_cast<int>(std::sqrt(flat_od.total() / 100000.0)));
    for (int y = 0; y < smoothed.rows; y += stride)
      for (int x = 0; x < smoothed.cols; x += stride)
        if (tissue.at<std::uint8_t>(y, x) &&
            smoothed.at<float>(y, x) - reference.at(x, y) < 0.5 * options.low_od) {
          const Eigen::Vector3d od = colour->mean_od(x, y);
          for (int c = 0; c < 3; ++c) samples[c].push_back(static_cast<float>(od[c]));
        }
    for (int c = 0; c < 3; ++c) unstained[c] = quantile(samples[c], 0.5);
  }
  const cv::Mat signal = reference.subtracted_from(smoothed);
  const float edge_threshold = static_cast<float>(2 * options.low_od);
  std::vector<Candidate> candidates;
  constexpr int kStripRows = 64;
  cv::Mat strip;
  for (int y0 = r; y0 < smoothed.rows - r; y0 += kStripRows) {
    const int y1 = std::min(smoothed.rows - r, y0 + kStripRows);
    // Rows y0 - r .. y1 + r of the surround; a filter on a row range reads the rows
    // beyond it from the whole image, so the strip equals the full-image blur.
    const cv::Mat rows = smoothed.rowRange(y0 - r, y1 + r);
    if (surround_weight > 0)
      cv::GaussianBlur(rows, strip, cv::Size(0, 0), surround_sigma, surround_sigma,
                       cv::BORDER_REPLICATE);
    const cv::Mat& surround = surround_weight > 0 ? strip : rows;
    for (int y = y0; y < y1; ++y) {
      const float* s = smoothed.ptr<float>(y);
      const float* signal_row = signal.ptr<float>(y);
      const std::uint8_t* ok = allowed.ptr<std::uint8_t>(y);
      const std::uint8_t* edge = edges.ptr<std::uint8_t>(y);
      for (int x = r; x < smoothed.cols - r; ++x) {
        if (!ok[x] || signal_row[x] < 0.9 * options.low_od ||
            (edge[x] && signal_row[x] < edge_threshold) ||
            !is_peak(smoothed, surround, y0 - r, surround_weight, x, y, r))
          continue;
        const float up = smoothed.at<float>(y - 1, x), down = smoothed.at<float>(y + 1, x);
        const double dx = parabola_offset(s[x - 1], s[x], s[x + 1]),
                     dy = parabola_offset(up, s[x], down);
        const double px = x + dx, py = y + dy;
        // Whether it is a cell: its pixel against the tint, which low_od was set on (the
        // pixels of non-expressing tissue). Its level: the peak's OD at its sub-pixel
        // position (the parabolas' values there), so that a cell's level does not depend on
        // where it falls on the pixel grid (up to 15% lower at a pixel corner).
        const double reference_here = reference.at(px, py);
        if (s[x] - reference_here < options.low_od) continue;
        const double value = s[x] + parabola_rise(s[x - 1], s[x], s[x + 1], dx) +
                             parabola_rise(up, s[x], down, dy) - reference_here;
        Candidate c{Vec2(px, py), x, y, value};
        if (colour) c.colour = colour->mean_od(x, y, r) - unstained;
        candidates.push_back(c);
      }
    }
  }
  if (colour) {
    std::tie(detection.stain, detection.stain_angle_limit_deg) = learn_stain(candidates, options);
  }
  std::vector<Vec2> off_colour;
  for (const Candidate& c : candidates) {
    if (detection.stain.norm() > 0 &&
        degrees_between(c.colour, detection.stain) > detection.stain_angle_limit_deg) {
      off_colour.push_back(c.position);
      continue;
    }
    detection.cells.push_back(
        {c.position, level_of(c.signal, options), static_cast<float>(c.signal), false});
  }
  detection.rejected_by_colour = static_cast<int>(off_colour.size());
  estimate_dense_areas(signal, allowed, diameter_px, off_colour, options, detection);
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
