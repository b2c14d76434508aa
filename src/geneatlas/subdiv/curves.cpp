#include "geneatlas/subdiv/curves.h"

#include <algorithm>

#include "geneatlas/core/error.h"

namespace geneatlas::subdiv {
namespace {

// Region on the left (and right) of level-0 edge e traversed from `from` to the other end.
std::pair<int, int> side_regions(const Level& level0,
                                 const std::vector<std::array<int, 2>>& edge_quads, int e,
                                 int from) {
  int left = -1, right = -1;
  for (int q : edge_quads[e]) {
    if (q < 0) continue;
    const auto& quad = level0.quads[q];
    for (int i = 0; i < 4; ++i)
      if (level0.quad_edges[q][i] == e) {
        // Counter-clockwise quads have their interior on the left of corner i -> i+1.
        (quad[i] == from ? left : right) = level0.quad_regions[q];
      }
  }
  return {left, right};
}

}  // namespace

std::vector<CreaseCurve> extract_crease_curves(const Hierarchy& hierarchy) {
  const Level& level0 = hierarchy.level(0);
  const int nv = level0.num_vertices;
  std::vector<std::vector<int>> vertex_creases(nv);
  for (int e = 0; e < level0.num_edges(); ++e)
    if (level0.edge_is_crease[e]) {
      vertex_creases[level0.edges[e][0]].push_back(e);
      vertex_creases[level0.edges[e][1]].push_back(e);
    }
  std::vector<std::array<int, 2>> edge_quads(level0.num_edges(), {-1, -1});
  for (int q = 0; q < level0.num_quads(); ++q)
    for (int e : level0.quad_edges[q]) (edge_quads[e][0] < 0 ? edge_quads[e][0] : edge_quads[e][1]) = q;

  auto is_break = [&](int v) {
    return level0.vertex_rules[v] == VertexRule::kCorner || vertex_creases[v].size() != 2;
  };
  std::vector<std::uint8_t> used(level0.num_edges(), 0);
  std::vector<CreaseCurve> curves;

  auto walk = [&](int start_vertex, int first_edge) {
    CreaseCurve curve;
    int v = start_vertex, e = first_edge;
    while (true) {
      used[e] = 1;
      const bool reversed = level0.edges[e][0] != v;
      curve.edges.push_back(e);
      curve.reversed.push_back(reversed ? 1 : 0);
      v = reversed ? level0.edges[e][0] : level0.edges[e][1];
      if (is_break(v)) break;
      const auto& around = vertex_creases[v];
      const int next = around[0] == e ? around[1] : around[0];
      if (used[next]) {  // back at the start of a closed loop
        curve.closed = true;
        break;
      }
      e = next;
    }
    auto [left, right] = side_regions(level0, edge_quads, curve.edges[0], start_vertex);
    const bool flip = left < 0 || (right >= 0 && left > right);
    if (flip) {
      std::reverse(curve.edges.begin(), curve.edges.end());
      std::reverse(curve.reversed.begin(), curve.reversed.end());
      for (auto& r : curve.reversed) r ^= 1;
      std::swap(left, right);
    }
    curve.left_region = left;
    curve.right_region = right;
    curves.push_back(std::move(curve));
  };

  for (int v = 0; v < nv; ++v)
    if (is_break(v))
      for (int e : vertex_creases[v])
        if (!used[e]) walk(v, e);
  for (int e = 0; e < level0.num_edges(); ++e)
    if (level0.edge_is_crease[e] && !used[e]) walk(level0.edges[e][0], e);
  return curves;
}

std::vector<int> curve_vertex_ids(const Hierarchy& hierarchy, const CreaseCurve& curve, int k) {
  const Level& level = hierarchy.level(k);
  const int span = 1 << k;
  std::vector<int> ids;
  ids.reserve(curve.edges.size() * span + 1);
  for (std::size_t i = 0; i < curve.edges.size(); ++i) {
    const int first = curve.edges[i] * span;
    if (!curve.reversed[i]) {
      for (int t = 0; t < span; ++t) ids.push_back(level.edges[first + t][0]);
    } else {
      for (int t = span - 1; t >= 0; --t) ids.push_back(level.edges[first + t][1]);
    }
  }
  if (!curve.closed) {
    const int last_edge = curve.edges.back() * span + (curve.reversed.back() ? 0 : span - 1);
    ids.push_back(level.edges[last_edge][curve.reversed.back() ? 0 : 1]);
  }
  return ids;
}

std::vector<CurvePolyline> crease_polylines(const Hierarchy& hierarchy,
                                            const std::vector<CreaseCurve>& curves,
                                            const Positions& level_k, int k) {
  GENEATLAS_ASSERT(level_k.rows() == hierarchy.level(k).num_vertices,
                   "positions do not match the level");
  std::vector<CurvePolyline> polylines;
  polylines.reserve(curves.size());
  for (const CreaseCurve& curve : curves) {
    CurvePolyline line;
    line.vertex_ids = curve_vertex_ids(hierarchy, curve, k);
    line.closed = curve.closed;
    line.left_region = curve.left_region;
    line.right_region = curve.right_region;
    const int n = static_cast<int>(line.vertex_ids.size());
    line.points.resize(n, 2);
    for (int i = 0; i < n; ++i) line.points.row(i) = level_k.row(line.vertex_ids[i]);
    line.normals.resize(n, 2);
    for (int i = 0; i < n; ++i) {
      const int prev = line.closed ? (i + n - 1) % n : std::max(i - 1, 0);
      const int next = line.closed ? (i + 1) % n : std::min(i + 1, n - 1);
      const Eigen::RowVector2d tangent = line.points.row(next) - line.points.row(prev);
      const double length = tangent.norm();
      line.normals.row(i) = length > 0 ? Eigen::RowVector2d(tangent.y(), -tangent.x()) / length
                                       : Eigen::RowVector2d(0, 0);
    }
    polylines.push_back(std::move(line));
  }
  return polylines;
}

}  // namespace geneatlas::subdiv
