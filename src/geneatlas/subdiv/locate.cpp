#include "geneatlas/subdiv/locate.h"

#include <algorithm>
#include <cmath>

#include "geneatlas/core/error.h"

namespace geneatlas::subdiv {

bool quad_contains(const std::array<Vec2, 4>& corners, const Vec2& p) {
  bool inside = false;
  for (int i = 0; i < 4; ++i) {
    const Vec2& a = corners[i];
    const Vec2& b = corners[(i + 1) % 4];
    if ((a.y() > p.y()) == (b.y() > p.y())) continue;  // half-open: [low y, high y)
    // Canonical order (lower endpoint first) so the neighbour sharing this edge computes
    // the very same floating-point value.
    const bool a_low = a.y() < b.y();
    const Vec2& low = a_low ? a : b;
    const Vec2& high = a_low ? b : a;
    if (cross(low, high, p) > 0) inside = !inside;  // p strictly left of the upward edge
  }
  return inside;
}

Vec2 bilinear_point(const std::array<Vec2, 4>& c, const Vec2& uv) {
  const double u = uv.x(), v = uv.y();
  return (1 - u) * (1 - v) * c[0] + u * (1 - v) * c[1] + u * v * c[2] + (1 - u) * v * c[3];
}

Vec2 bilinear_coordinates(const std::array<Vec2, 4>& c, const Vec2& p) {
  Vec2 uv(0.5, 0.5);
  const double size = (c[2] - c[0]).norm() + (c[3] - c[1]).norm();
  for (int iteration = 0; iteration < 30; ++iteration) {
    const double u = uv.x(), v = uv.y();
    const Vec2 residual = bilinear_point(c, uv) - p;
    const Vec2 du = (1 - v) * (c[1] - c[0]) + v * (c[2] - c[3]);
    const Vec2 dv = (1 - u) * (c[3] - c[0]) + u * (c[2] - c[1]);
    const double det = du.x() * dv.y() - du.y() * dv.x();
    if (std::abs(det) < 1e-300) break;
    // Newton step: solve [du dv] * step = residual (Cramer's rule).
    uv -= Vec2(residual.x() * dv.y() - residual.y() * dv.x(), du.x() * residual.y() - du.y() * residual.x()) / det;
    if (residual.norm() < 1e-12 * size) break;
  }
  return uv;
}

QuadLocator::QuadLocator(const Level& level, const Positions& positions, double bucket_size) {
  GENEATLAS_ASSERT(positions.rows() == level.num_vertices, "positions do not match the level");
  const int n = level.num_quads();
  corners_.resize(n);
  if (n == 0) {
    bucket_offsets_.assign(2, 0);
    return;
  }
  Vec2 lo = positions.row(level.quads[0][0]).transpose(), hi = lo;
  double box_sum = 0;
  for (int q = 0; q < n; ++q) {
    Vec2 qlo = positions.row(level.quads[q][0]).transpose(), qhi = qlo;
    for (int i = 0; i < 4; ++i) {
      corners_[q][i] = positions.row(level.quads[q][i]).transpose();
      qlo = qlo.cwiseMin(corners_[q][i]);
      qhi = qhi.cwiseMax(corners_[q][i]);
    }
    lo = lo.cwiseMin(qlo);
    hi = hi.cwiseMax(qhi);
    box_sum += (qhi - qlo).maxCoeff();
  }
  if (bucket_size <= 0) bucket_size = std::max(box_sum / n, 1e-12);
  // Never more than ~4 buckets per quad, whatever the caller asked for.
  const Vec2 extent = (hi - lo).cwiseMax(1e-12);
  bucket_size = std::max(bucket_size, std::sqrt(extent.x() * extent.y() / (4.0 * n)));
  origin_ = lo;
  inverse_bucket_ = 1.0 / bucket_size;
  columns_ = std::max(1, static_cast<int>(std::floor(extent.x() * inverse_bucket_)) + 1);
  rows_ = std::max(1, static_cast<int>(std::floor(extent.y() * inverse_bucket_)) + 1);

  struct Range {
    int c0, c1, r0, r1;
  };
  std::vector<Range> ranges(n);
  auto bucket_of = [&](double v, double o, int count) {
    return std::clamp(static_cast<int>(std::floor((v - o) * inverse_bucket_)), 0, count - 1);
  };
  bucket_offsets_.assign(static_cast<std::size_t>(columns_) * rows_ + 1, 0);
  for (int q = 0; q < n; ++q) {
    Vec2 qlo = corners_[q][0], qhi = qlo;
    for (const Vec2& c : corners_[q]) {
      qlo = qlo.cwiseMin(c);
      qhi = qhi.cwiseMax(c);
    }
    Range& r = ranges[q];
    r = {bucket_of(qlo.x(), origin_.x(), columns_), bucket_of(qhi.x(), origin_.x(), columns_),
         bucket_of(qlo.y(), origin_.y(), rows_), bucket_of(qhi.y(), origin_.y(), rows_)};
    for (int row = r.r0; row <= r.r1; ++row)
      for (int col = r.c0; col <= r.c1; ++col) ++bucket_offsets_[static_cast<std::size_t>(row) * columns_ + col + 1];
  }
  for (std::size_t b = 1; b < bucket_offsets_.size(); ++b) bucket_offsets_[b] += bucket_offsets_[b - 1];
  bucket_quads_.resize(bucket_offsets_.back());
  std::vector<int> fill(bucket_offsets_.begin(), bucket_offsets_.end() - 1);
  for (int q = 0; q < n; ++q) {
    const Range& r = ranges[q];
    for (int row = r.r0; row <= r.r1; ++row)
      for (int col = r.c0; col <= r.c1; ++col)
        bucket_quads_[fill[static_cast<std::size_t>(row) * columns_ + col]++] = q;  // ascending q per bucket
  }
}

int QuadLocator::locate(const Vec2& p) const {
  const double fx = (p.x() - origin_.x()) * inverse_bucket_;
  const double fy = (p.y() - origin_.y()) * inverse_bucket_;
  // Points on the far edge of the box (fx == columns_) belong to the last bucket. The
  // bucket index is monotonic in p, so a point inside a quad lands in one of its buckets.
  if (!(fx >= 0 && fy >= 0 && fx <= columns_ && fy <= rows_)) return -1;
  const int c = std::min(static_cast<int>(fx), columns_ - 1);
  const int r = std::min(static_cast<int>(fy), rows_ - 1);
  const std::size_t b = static_cast<std::size_t>(r) * columns_ + c;
  for (int i = bucket_offsets_[b]; i < bucket_offsets_[b + 1]; ++i)
    if (quad_contains(corners_[bucket_quads_[i]], p)) return bucket_quads_[i];
  return -1;
}

}  // namespace geneatlas::subdiv
