#include "geneatlas/image/boundary.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <unordered_map>

#include "geneatlas/core/error.h"
#include "geneatlas/image/optical_density.h"

namespace geneatlas::image {

namespace {

constexpr double kDenseStepPx = 0.5;

// A closed polyline resampled at `count` points equally spaced in arc length.
std::vector<Vec2> resample_closed(const std::vector<Vec2>& line, long count) {
  const std::size_t n = line.size();
  const auto at = [&](std::size_t i) { return line[i % n]; };
  std::vector<double> cumulative(n + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    cumulative[i + 1] = cumulative[i] + (at(i + 1) - at(i)).norm();
  const double length = cumulative[n];
  std::vector<Vec2> out(static_cast<std::size_t>(count));
  std::size_t segment = 0;
  for (long k = 0; k < count; ++k) {
    const double s = length * k / count;
    while (segment + 1 < n && cumulative[segment + 1] <= s) ++segment;
    const double span = cumulative[segment + 1] - cumulative[segment];
    const double t = span > 0 ? (s - cumulative[segment]) / span : 0.0;
    out[k] = at(segment) + t * (at(segment + 1) - at(segment));
  }
  return out;
}

double closed_length(const std::vector<Vec2>& line) {
  double length = 0;
  for (std::size_t i = 0; i < line.size(); ++i)
    length += (line[(i + 1) % line.size()] - line[i]).norm();
  return length;
}

std::vector<double> gaussian_weights(double sigma_samples, std::size_t max_radius) {
  const auto radius =
      std::min<std::size_t>(max_radius, static_cast<std::size_t>(std::ceil(3 * sigma_samples)));
  std::vector<double> w(radius + 1);
  double total = 0;
  for (std::size_t k = 0; k <= radius; ++k) {
    w[k] = sigma_samples > 0 ? std::exp(-0.5 * k * k / (sigma_samples * sigma_samples))
                             : (k == 0 ? 1.0 : 0.0);
    total += k == 0 ? w[k] : 2 * w[k];
  }
  for (double& x : w) x /= total;
  return w;
}

// Gaussian average of a closed sequence around index i (weights from gaussian_weights).
Vec2 smoothed_at(const std::vector<Vec2>& p, long i, const std::vector<double>& w) {
  const long n = static_cast<long>(p.size());
  Vec2 sum = w[0] * p[((i % n) + n) % n];
  for (long k = 1; k < static_cast<long>(w.size()); ++k)
    sum += w[k] * (p[(((i + k) % n) + n) % n] + p[(((i - k) % n) + n) % n]);
  return sum;
}

std::vector<Vec2> smoothed_closed(const std::vector<Vec2>& p, const std::vector<double>& w) {
  std::vector<Vec2> out(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) out[i] = smoothed_at(p, static_cast<long>(i), w);
  return out;
}

double signed_area(const std::vector<Vec2>& p) {
  double a = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec2& u = p[i];
    const Vec2& v = p[(i + 1) % p.size()];
    a += u.x() * v.y() - v.x() * u.y();
  }
  return 0.5 * a;
}

float bilinear(const cv::Mat& field, double x, double y) {
  x = std::clamp(x, 0.0, field.cols - 1.0);
  y = std::clamp(y, 0.0, field.rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), field.cols - 2 < 0 ? 0 : field.cols - 2);
  const int y0 = std::min(static_cast<int>(y), field.rows - 2 < 0 ? 0 : field.rows - 2);
  const int x1 = std::min(x0 + 1, field.cols - 1), y1 = std::min(y0 + 1, field.rows - 1);
  const double fx = x - x0, fy = y - y0;
  const float* r0 = field.ptr<float>(y0);
  const float* r1 = field.ptr<float>(y1);
  return static_cast<float>((1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x1]) +
                            fy * ((1 - fx) * r1[x0] + fx * r1[x1]));
}

// Offset along the outward normal of the edge's midpoint: where the field falls through
// half way between the tissue just inside (the lower quartile of 1.5-4 px in) and the glass
// just outside (the median of 2.5-4 px out), the crossing nearest the start. Real sections
// fade towards their cut edges, so the tissue level of the whole image is not the level of
// the step a careful eye marks. Where that step is fainter than `min_step` (no glass
// outside, a bubble), the crossing of `threshold`; 0.5 px (the edge between the boundary
// pixel and the next one outside) when there is none.
double edge_crossing(const cv::Mat& field, double threshold, double min_step, const Vec2& p,
                     const Vec2& n) {
  constexpr double kStep = 0.25, kInside = -4.0, kOutside = 4.0;
  constexpr int kSamples = static_cast<int>((kOutside - kInside) / kStep) + 1;
  std::array<float, kSamples> f;
  std::vector<float> inside, outside;
  for (int i = 0; i < kSamples; ++i) {
    const double t = kInside + i * kStep;
    f[i] = bilinear(field, p.x() + t * n.x(), p.y() + t * n.y());
    if (t <= -1.5) inside.push_back(f[i]);
    if (t >= 2.5) outside.push_back(f[i]);
  }
  const double tissue = quantile(inside, 0.25), glass = quantile(outside, 0.5);
  const double level = tissue - glass >= min_step ? 0.5 * (tissue + glass) : threshold;
  double best = 0.5, best_distance = 1e9;
  for (int i = 1; i < kSamples; ++i) {
    const double t = kInside + i * kStep;
    if (t < -2.0 || t > 3.0 + 1e-9 || !(f[i - 1] >= level && f[i] < level)) continue;
    const double crossing = t - kStep + kStep * (f[i - 1] - level) / (f[i - 1] - f[i]);
    if (std::abs(crossing) < best_distance) {
      best_distance = std::abs(crossing);
      best = crossing;
    }
  }
  return best;
}

BoundaryPoints make_points(const std::vector<Vec2>& points, const std::vector<Vec2>& normals,
                           std::vector<int> piece) {
  BoundaryPoints out;
  out.points.resize(static_cast<Eigen::Index>(points.size()), 2);
  out.normals.resize(static_cast<Eigen::Index>(points.size()), 2);
  for (std::size_t i = 0; i < points.size(); ++i) {
    out.points.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
    out.normals.row(static_cast<Eigen::Index>(i)) = normals[i].transpose();
  }
  out.piece = std::move(piece);
  return out;
}

}  // namespace

BoundaryPoints outer_boundary(const Segmentation& segmentation, double pixel_size_um,
                              const BoundaryOptions& options) {
  GENEATLAS_ASSERT(pixel_size_um > 0, "pixel size must be positive");
  std::vector<Vec2> points, normals;
  std::vector<int> piece;
  for (std::size_t o = 0; o < segmentation.outlines.size(); ++o) {
    const auto& contour = segmentation.outlines[o];
    if (contour.size() < 3) continue;
    // A dense, evenly spaced copy of the pixel chain, smoothed twice: lightly for the
    // positions, more for the tangents. Spacing is measured along the smoothed curve (the
    // staircase of the pixel chain is ~5% longer than the outline it follows).
    std::vector<Vec2> chain(contour.size());
    for (std::size_t i = 0; i < contour.size(); ++i) chain[i] = Vec2(contour[i].x, contour[i].y);
    const std::vector<Vec2> dense =
        resample_closed(chain, std::max(8L, std::lround(closed_length(chain) / kDenseStepPx)));
    const auto half = dense.size() / 2 - 1;
    const auto position_w =
        gaussian_weights(options.position_smoothing_um / pixel_size_um / kDenseStepPx, half);
    const auto normal_w =
        gaussian_weights(options.normal_smoothing_um / pixel_size_um / kDenseStepPx, half);
    const std::vector<Vec2> smooth = smoothed_closed(dense, position_w);
    const std::vector<Vec2> smoother = smoothed_closed(dense, normal_w);
    const double outward_sign = signed_area(dense) > 0 ? 1.0 : -1.0;
    const long count =
        std::max(3L, std::lround(closed_length(smooth) / (options.spacing_um / pixel_size_um)));
    const std::vector<Vec2> samples = resample_closed(smooth, count);
    const std::vector<Vec2> tangent_samples = resample_closed(smoother, 2 * count);
    for (long k = 0; k < count; ++k) {
      const Vec2 tangent =
          tangent_samples[2 * k + 1] - tangent_samples[(2 * k + 2 * count - 1) % (2 * count)];
      if (tangent.norm() < 1e-12) continue;
      const Vec2 normal = outward_sign * Vec2(tangent.y(), -tangent.x()).normalized();
      Vec2 p = samples[k];
      if (options.refine_subpixel && !segmentation.smoothed_od.empty())
        p += edge_crossing(segmentation.smoothed_od, segmentation.threshold_od,
                           segmentation.edge_threshold_od - segmentation.background_od, p,
                           normal) *
             normal;
      points.push_back(p);
      normals.push_back(normal);
      piece.push_back(static_cast<int>(o));
    }
  }
  return make_points(points, normals, std::move(piece));
}

BoundaryPoints internal_edges(const cv::Mat& flat_od, const Segmentation& segmentation,
                              double pixel_size_um, const InternalEdgeOptions& options) {
  GENEATLAS_ASSERT(flat_od.type() == CV_32F && flat_od.size() == segmentation.mask.size(),
                   "flattened OD expected");
  if (segmentation.outlines.empty()) return {};
  // The edges are smoothed over several pixels anyway: work at a reduced resolution
  // (factor 2 at the defaults), with pixel_size_um standing for the reduced pixel.
  const int factor = std::max(1, static_cast<int>(options.smoothing_um / pixel_size_um / 1.5));
  cv::Mat od = flat_od, tissue = segmentation.tissue;
  if (factor > 1) {
    const cv::Size reduced(std::max(1, flat_od.cols / factor), std::max(1, flat_od.rows / factor));
    cv::resize(flat_od, od, reduced, 0, 0, cv::INTER_AREA);
    cv::resize(segmentation.tissue, tissue, reduced, 0, 0, cv::INTER_AREA);
    cv::compare(tissue, 254, tissue, cv::CMP_GT);  // blocks entirely of tissue
    pixel_size_um *= factor;
  }
  // Cells are small dark peaks; a grey opening a little larger than a cell removes them.
  const int cell_px =
      std::max(3, static_cast<int>(std::lround(options.cell_removal_um / pixel_size_um)) | 1);
  cv::Mat field;
  cv::morphologyEx(od, field, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, {cell_px, cell_px}));
  const double sigma = options.smoothing_um / pixel_size_um;
  cv::GaussianBlur(field, field, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  cv::Mat gx, gy;
  cv::Sobel(field, gx, CV_32F, 1, 0, 3, 1.0 / 8);
  cv::Sobel(field, gy, CV_32F, 0, 1, 3, 1.0 / 8);
  // A blurred step of height h has peak gradient h / (sigma sqrt(2 pi)).
  const double min_gradient = options.min_step_od / (sigma * std::sqrt(2 * std::numbers::pi));
  const double scale = 1000.0 / min_gradient;
  cv::Mat dx, dy, edges;
  gx.convertTo(dx, CV_16S, scale);
  gy.convertTo(dy, CV_16S, scale);
  cv::Canny(dx, dy, edges, 500, 1000, true);
  const int margin =
      std::max(1, static_cast<int>(std::lround(options.border_margin_um / pixel_size_um)));
  cv::Mat inner;
  cv::erode(tissue, inner,
            cv::getStructuringElement(cv::MORPH_RECT, {2 * margin + 1, 2 * margin + 1}));
  edges &= inner;
  cv::Mat labels;
  const int count = cv::connectedComponents(edges, labels, 8, CV_32S);
  // Long curves only: enough pixels, and spread out (a ring around a clump of cells is
  // compact).
  std::vector<int> sizes(count, 0);
  std::vector<cv::Rect> extents(count);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const int label = labels.at<int>(y, x);
      extents[label] =
          sizes[label]++ ? (extents[label] | cv::Rect(x, y, 1, 1)) : cv::Rect(x, y, 1, 1);
    }
  const double min_pixels = options.min_length_um / pixel_size_um;
  std::vector<char> long_edge(count, 0);
  for (int label = 1; label < count; ++label)
    long_edge[label] = sizes[label] >= min_pixels &&
                       std::max(extents[label].width, extents[label].height) >= 0.5 * min_pixels;
  const double spacing = options.spacing_um / pixel_size_um;
  // Thin each long edge to points about `spacing` apart with a hash grid of that cell size.
  std::unordered_map<long long, std::vector<Vec2>> grid;
  const auto key = [](long gx_, long gy_) { return (gx_ << 32) ^ (gy_ & 0xffffffffL); };
  std::vector<Vec2> points, normals;
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const int label = labels.at<int>(y, x);
      if (!long_edge[label]) continue;
      const Vec2 p(x, y);
      const long cx = static_cast<long>(x / spacing), cy = static_cast<long>(y / spacing);
      bool near = false;
      for (long dyc = -1; dyc <= 1 && !near; ++dyc)
        for (long dxc = -1; dxc <= 1 && !near; ++dxc) {
          const auto it = grid.find(key(cx + dxc, cy + dyc));
          if (it == grid.end()) continue;
          for (const Vec2& q : it->second)
            if ((q - p).norm() < spacing) near = true;
        }
      if (near) continue;
      const Vec2 gradient(gx.at<float>(y, x), gy.at<float>(y, x));
      if (gradient.norm() < 1e-12) continue;
      grid[key(cx, cy)].push_back(p);
      points.push_back((p.array() + 0.5) * factor - 0.5);  // back to full-resolution pixels
      normals.push_back(-gradient.normalized());           // OD falls toward the lighter side
    }
  return make_points(points, normals, std::vector<int>(points.size(), -1));
}

Positions to_um(const Positions& pixels, double pixel_size_um) { return pixels * pixel_size_um; }

}  // namespace geneatlas::image
