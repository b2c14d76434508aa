#pragma once
// A uniform grid of buckets over 2-D items (points, or segments by their bounding boxes),
// for exact nearest searches that visit only the items near a query: the outline
// distances and the eq. 1 matches compare thousands of boundary points with thousands of
// outline vertices, which brute force does in O(points x vertices) per pose.
//
// Written here rather than taken from a library: the neighbours wanted are segments as
// well as points, exactly (the fit's results must not change), and the grid is ~60 lines;
// CGAL's 2-D AABB tree is not in Debian 12's CGAL 5.5, and FLANN's k-d trees are
// approximate.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "geneatlas/core/geometry.h"

namespace geneatlas::fit {

struct Box {
  Vec2 min, max;
};

// Each row of `points` as a box of no extent.
inline std::vector<Box> point_boxes(const Positions& points) {
  std::vector<Box> boxes(static_cast<std::size_t>(points.rows()));
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Vec2 p = points.row(i).transpose();
    boxes[static_cast<std::size_t>(i)] = {p, p};
  }
  return boxes;
}

class GridIndex {
 public:
  // Buckets `items` in square cells of side `cell` (> 0) covering `bounds` (which must
  // contain every item; queries may lie anywhere).
  // Non-finite bounds (a diverged pose) make one cell: every search is then a full scan.
  // At most 4096 cells along an axis: items beyond sit in the last cells, which the
  // searches still visit before they could stop (they only come earlier than their
  // distance says).
  GridIndex(const std::vector<Box>& items, const Box& bounds, double cell)
      : origin_(bounds.min), cell_(cell), columns_(cells_across(bounds.min.x(), bounds.max.x(), cell)),
        rows_(cells_across(bounds.min.y(), bounds.max.y(), cell)),
        start_(static_cast<std::size_t>(columns_) * rows_ + 1, 0) {
    // Counting sort into one array: start_[c] .. start_[c + 1] are cell c's items.
    for (int pass = 0; pass < 2; ++pass) {
      if (pass == 1) {
        for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
        members_.resize(start_.back());
      }
      std::vector<std::uint32_t> filled(pass == 1 ? start_.size() : 0, 0);
      for (std::size_t i = 0; i < items.size(); ++i) {
        const int x0 = column(items[i].min.x()), x1 = column(items[i].max.x());
        const int y0 = row(items[i].min.y()), y1 = row(items[i].max.y());
        for (int y = y0; y <= y1; ++y)
          for (int x = x0; x <= x1; ++x) {
            const std::size_t c = static_cast<std::size_t>(y) * columns_ + x;
            if (pass == 0) ++start_[c + 1];
            else members_[start_[c] + filled[c]++] = static_cast<std::uint32_t>(i);
          }
      }
    }
  }

  double cell() const { return cell_; }
  // The grid cell of a coordinate, clamped to the grid: an item within one cell of a
  // query outside the grid still lies in the ring 0 or 1 around the clamped cell.
  int column(double x) const { return clamp_index((x - origin_.x()) / cell_, columns_); }
  int row(double y) const { return clamp_index((y - origin_.y()) / cell_, rows_); }
  // Calls visit(item) for the items of the grid cells at Chebyshev distance exactly r
  // from cell (cx, cy) (an item spanning several cells may come more than once).
  template <typename Visit>
  void visit_ring(int cx, int cy, int r, Visit&& visit) const {
    for (int y = cy - r; y <= cy + r; ++y) {
      if (y < 0 || y >= rows_) continue;
      const bool edge_row = y == cy - r || y == cy + r;
      for (int x = cx - r; x <= cx + r; x += (edge_row || r == 0) ? 1 : 2 * r) {
        if (x < 0 || x >= columns_) continue;
        const std::size_t c = static_cast<std::size_t>(y) * columns_ + x;
        for (std::uint32_t k = start_[c]; k < start_[c + 1]; ++k) visit(members_[k]);
      }
    }
  }
  // Rings beyond this around any cell of the grid hold nothing.
  int max_ring() const { return std::max(columns_, rows_); }

  // The nearest search: visits ring after ring around p's cell while `best()` (the
  // smallest distance found so far, not squared) exceeds what the visited rings guarantee
  // (after ring r, an item not yet seen is at least r cells from p, which must lie in the
  // grid).
  template <typename Visit, typename Best>
  void visit_nearest(const Vec2& p, Visit&& visit, Best&& best) const {
    const int cx = column(p.x()), cy = row(p.y());
    for (int r = 0; r <= max_ring(); ++r) {
      visit_ring(cx, cy, r, visit);
      if (best() <= r * cell_) return;
    }
  }

 private:
  static int clamp_index(double i, int n) {
    if (!std::isfinite(i)) return i > 0 ? n - 1 : 0;  // NaN: the first cell
    return static_cast<int>(std::clamp(std::floor(i), 0.0, static_cast<double>(n - 1)));
  }
  static int cells_across(double from, double to, double cell) {
    const double cells = std::floor((to - from) / cell) + 1;
    return std::isfinite(cells) && cells >= 1 ? static_cast<int>(std::min(cells, 4096.0)) : 1;
  }

  Vec2 origin_;
  double cell_;
  int columns_, rows_;
  std::vector<std::uint32_t> start_;
  std::vector<std::uint32_t> members_;
};

}  // namespace geneatlas::fit
