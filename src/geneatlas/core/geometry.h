#pragma once
// Small planar geometry types shared by every module.
//
// Positions are an n x 2 row-major matrix: row i is vertex i's (x, y), so the memory is
// x0 y0 x1 y1 ..., which a solver can view as one interleaved vector of length 2n.
#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace geneatlas {

using Vec2 = Eigen::Vector2d;
using Positions = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
// Row-major so that applying it row by row (one output vertex at a time) is contiguous.
using SparseMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;

// z-component of (b - a) x (c - a): positive when a, b, c turn counter-clockwise.
inline double cross(const Vec2& a, const Vec2& b, const Vec2& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

// Signed area of the polygon a b c d (shoelace); positive when counter-clockwise.
inline double signed_quad_area(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  return 0.5 * ((a.x() * b.y() - b.x() * a.y()) + (b.x() * c.y() - c.x() * b.y()) +
                (c.x() * d.y() - d.x() * c.y()) + (d.x() * a.y() - a.x() * d.y()));
}

}  // namespace geneatlas
