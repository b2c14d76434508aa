#include "geneatlas/fit/alignment.h"

#include <algorithm>
#include <limits>
#include <map>
#include <numbers>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"
#include "geneatlas/fit/grid_index.h"

namespace geneatlas::fit {

Moments mask_moments(const cv::Mat& mask) {
  if (mask.empty() || mask.type() != CV_8U) throw Error("tissue mask: expected a non-empty CV_8U image");
  const cv::Moments m = cv::moments(mask, /*binaryImage=*/true);
  if (m.m00 <= 0) throw Error("tissue mask: no tissue pixel");
  Moments out;
  out.area = m.m00;
  out.centroid = Vec2(m.m10 / m.m00 + 0.5, m.m01 / m.m00 + 0.5);
  // Each pixel is a unit square, whose own variance is 1/12 along each axis.
  out.covariance << m.mu20 / m.m00 + 1.0 / 12, m.mu11 / m.m00, m.mu11 / m.m00, m.mu02 / m.m00 + 1.0 / 12;
  return out;
}

Moments quad_moments(const subdiv::Level& level, const Positions& positions) {
  GENEATLAS_ASSERT(positions.rows() == level.num_vertices, "positions do not match the level");
  // Polygon moments by Green's theorem, about a reference point for numerical stability.
  const Vec2 ref = positions.colwise().mean().transpose();
  double area = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  for (const mesh::Quad& quad : level.quads) {
    double qa = 0, qx = 0, qy = 0, qxx = 0, qyy = 0, qxy = 0;
    for (int i = 0; i < 4; ++i) {
      const Vec2 a = positions.row(quad[i]).transpose() - ref;
      const Vec2 b = positions.row(quad[(i + 1) % 4]).transpose() - ref;
      const double c = a.x() * b.y() - b.x() * a.y();
      qa += c / 2;
      qx += (a.x() + b.x()) * c / 6;
      qy += (a.y() + b.y()) * c / 6;
      qxx += (a.x() * a.x() + a.x() * b.x() + b.x() * b.x()) * c / 12;
      qyy += (a.y() * a.y() + a.y() * b.y() + b.y() * b.y()) * c / 12;
      qxy += (a.x() * b.y() + 2 * a.x() * a.y() + 2 * b.x() * b.y() + b.x() * a.y()) * c / 24;
    }
    const double sign = qa < 0 ? -1.0 : 1.0;
    area += sign * qa, sx += sign * qx, sy += sign * qy;
    sxx += sign * qxx, syy += sign * qyy, sxy += sign * qxy;
  }
  Moments out;
  if (area <= 0) return out;
  out.area = area;
  const Vec2 mean(sx / area, sy / area);
  out.centroid = mean + ref;
  out.covariance << sxx / area - mean.x() * mean.x(), sxy / area - mean.x() * mean.y(),
      sxy / area - mean.x() * mean.y(), syy / area - mean.y() * mean.y();
  return out;
}

std::array<viz::PixelMap, 4> pca_candidates(const Moments& atlas, const Moments& tissue) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> atlas_axes(atlas.covariance);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> tissue_axes(tissue.covariance);
  // Eigenvalues ascending: column 1 is the major axis.
  if (!(atlas_axes.eigenvalues()(0) > 0)) throw Error("atlas: its outline has a degenerate covariance");
  if (!(tissue_axes.eigenvalues()(0) > 0)) throw Error("tissue mask: degenerate covariance (a line or a point)");
  Eigen::Matrix2d atlas_frame, tissue_frame;
  atlas_frame << atlas_axes.eigenvectors().col(1), atlas_axes.eigenvectors().col(0);
  tissue_frame << tissue_axes.eigenvectors().col(1), tissue_axes.eigenvectors().col(0);
  const double major_scale = std::sqrt(tissue_axes.eigenvalues()(1) / atlas_axes.eigenvalues()(1));
  const double minor_scale = std::sqrt(tissue_axes.eigenvalues()(0) / atlas_axes.eigenvalues()(0));
  std::array<viz::PixelMap, 4> candidates;
  for (int c = 0; c < 4; ++c) {
    const double major_sign = (c & 1) ? -1.0 : 1.0, minor_sign = (c & 2) ? -1.0 : 1.0;
    const Eigen::Matrix2d scale = Eigen::Vector2d(major_sign * major_scale, minor_sign * minor_scale).asDiagonal();
    candidates[c].linear = tissue_frame * scale * atlas_frame.transpose();
    candidates[c].offset = tissue.centroid - candidates[c].linear * atlas.centroid;
  }
  return candidates;
}

double axis_ratio(const Moments& moments) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> axes(moments.covariance);
  return axes.eigenvalues()(0) > 0 ? std::sqrt(axes.eigenvalues()(1) / axes.eigenvalues()(0))
                                   : std::numeric_limits<double>::infinity();
}

std::vector<viz::PixelMap> alignment_candidates(const Moments& atlas, const Moments& tissue, double round_axis_ratio) {
  const std::array<viz::PixelMap, 4> pca = pca_candidates(atlas, tissue);
  std::vector<viz::PixelMap> candidates(pca.begin(), pca.end());
  if (axis_ratio(atlas) >= round_axis_ratio && axis_ratio(tissue) >= round_axis_ratio) return candidates;
  const double scale = std::sqrt(tissue.area / atlas.area);
  constexpr int kTurns = 12;
  for (int turn = 0; turn < kTurns; ++turn) {
    const double angle = 2 * std::numbers::pi * turn / kTurns;
    const Eigen::Matrix2d rotation = Eigen::Rotation2Dd(angle).toRotationMatrix();
    for (const double mirror : {1.0, -1.0}) {
      viz::PixelMap map;
      map.linear = scale * rotation * Eigen::Vector2d(1.0, mirror).asDiagonal();
      map.offset = tissue.centroid - map.linear * atlas.centroid;
      candidates.push_back(map);
    }
  }
  return candidates;
}

std::vector<std::vector<int>> outline_loops(const subdiv::Hierarchy& hierarchy,
                                            const std::vector<subdiv::CreaseCurve>& curves, int k) {
  std::vector<std::vector<int>> loops, open_curves;
  std::multimap<int, int> curve_starting_at;
  for (const subdiv::CreaseCurve& curve : curves) {
    if (!curve.on_outer_boundary()) continue;
    std::vector<int> ids = subdiv::curve_vertex_ids(hierarchy, curve, k);
    if (curve.closed) {
      loops.push_back(std::move(ids));
    } else {
      curve_starting_at.emplace(ids.front(), static_cast<int>(open_curves.size()));
      open_curves.push_back(std::move(ids));
    }
  }
  std::vector<bool> used(open_curves.size(), false);
  for (std::size_t start = 0; start < open_curves.size(); ++start) {
    if (used[start]) continue;
    std::vector<int> loop;
    int current = static_cast<int>(start);
    while (current >= 0 && !used[current]) {
      used[current] = true;
      const std::vector<int>& ids = open_curves[current];
      loop.insert(loop.end(), ids.begin(), ids.end() - 1);  // the last is the next one's first
      current = -1;
      const auto [first, last] = curve_starting_at.equal_range(ids.back());
      for (auto it = first; it != last; ++it)
        if (!used[it->second]) current = it->second;
    }
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  return loops;
}

cv::Mat rasterize_outline(const std::vector<std::vector<int>>& loops, const Positions& positions,
                          cv::Size size) {
  constexpr int kShift = 4;  // 1/16-pixel precision, as in viz::rasterize_quads
  constexpr double kScale = 1 << kShift;
  std::vector<std::vector<cv::Point>> polygons;
  for (const std::vector<int>& loop : loops) {
    std::vector<cv::Point>& polygon = polygons.emplace_back();
    for (int v : loop)
      polygon.emplace_back(cvRound((positions(v, 0) - 0.5) * kScale), cvRound((positions(v, 1) - 0.5) * kScale));
  }
  cv::Mat mask(size, CV_8U, cv::Scalar(0));
  cv::fillPoly(mask, polygons, cv::Scalar(255), cv::LINE_8, kShift);
  return mask;
}

double overlap_error(const cv::Mat& outline_mask, const cv::Mat& tissue_mask) {
  if (outline_mask.size() != tissue_mask.size())
    throw Error(fmt::format("overlap error: outline {}x{} and tissue mask {}x{} differ in size",
                            outline_mask.cols, outline_mask.rows, tissue_mask.cols, tissue_mask.rows));
  const cv::Mat tissue = tissue_mask != 0, outline = outline_mask != 0;
  const int tissue_area = cv::countNonZero(tissue);
  if (tissue_area == 0) throw Error("overlap error: the tissue mask is empty");
  cv::Mat differ;
  cv::bitwise_xor(tissue, outline, differ);
  return static_cast<double>(cv::countNonZero(differ)) / tissue_area;
}

namespace {

double mean_of_smallest(std::vector<double> values, double keep) {
  const std::size_t n = std::max<std::size_t>(1, static_cast<std::size_t>(keep * values.size()));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(n - 1), values.end());
  double sum = 0;
  for (std::size_t i = 0; i < n; ++i) sum += values[i];
  return sum / n;
}

double segment_distance2(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double length2 = ab.squaredNorm();
  const double t = length2 > 0 ? std::clamp((p - a).dot(ab) / length2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).squaredNorm();
}

}  // namespace

double trimmed_outline_distance(const Positions& points, const std::vector<std::vector<int>>& loops,
                                const Positions& positions, double keep) {
  std::vector<int> vertices;
  std::vector<std::pair<int, int>> segments;  // consecutive vertices of a loop
  for (const std::vector<int>& loop : loops)
    for (std::size_t i = 0; i < loop.size(); ++i) {
      vertices.push_back(loop[i]);
      segments.push_back({loop[i], loop[(i + 1) % loop.size()]});
    }
  if (points.rows() == 0 || vertices.empty()) throw Error("outline distance: no boundary point or no outline vertex");
  // Both ways through grids over everything (grid_index.h), about two items per cell.
  Box bounds{points.row(0).transpose(), points.row(0).transpose()};
  const auto include = [&](const Vec2& p) {
    bounds.min = bounds.min.cwiseMin(p);
    bounds.max = bounds.max.cwiseMax(p);
  };
  for (Eigen::Index j = 0; j < points.rows(); ++j) include(points.row(j).transpose());
  for (int v : vertices) include(positions.row(v).transpose());
  const Vec2 extent = bounds.max - bounds.min;
  const double items = static_cast<double>(points.rows() + vertices.size());
  const double cell = std::max({std::sqrt(extent.x() * extent.y() * 2 / items), (extent.x() + extent.y()) / 4096, 1e-9});

  std::vector<Box> segment_boxes;
  for (const auto& [a, b] : segments) {
    const Vec2 pa = positions.row(a).transpose(), pb = positions.row(b).transpose();
    segment_boxes.push_back({pa.cwiseMin(pb), pa.cwiseMax(pb)});
  }
  const GridIndex outline_grid(segment_boxes, bounds, cell);
  std::vector<double> to_outline(points.rows());
  for (Eigen::Index j = 0; j < points.rows(); ++j) {
    const Vec2 p = points.row(j).transpose();
    double best = std::numeric_limits<double>::max();
    outline_grid.visit_nearest(
        p,
        [&](std::uint32_t s) {
          best = std::min(best, segment_distance2(p, positions.row(segments[s].first).transpose(),
                                                  positions.row(segments[s].second).transpose()));
        },
        [&] { return std::sqrt(best); });
    to_outline[j] = std::sqrt(best);
  }

  const GridIndex point_grid(point_boxes(points), bounds, cell);
  std::vector<double> to_points(vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const Vec2 a = positions.row(vertices[i]).transpose();
    double best = std::numeric_limits<double>::max();
    point_grid.visit_nearest(
        a, [&](std::uint32_t j) { best = std::min(best, (a - points.row(j).transpose()).squaredNorm()); },
        [&] { return std::sqrt(best); });
    to_points[i] = std::sqrt(best);
  }
  return mean_of_smallest(std::move(to_outline), keep) + mean_of_smallest(std::move(to_points), keep);
}

}  // namespace geneatlas::fit
