#include "geneatlas/mesh/quad_mesh.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <unordered_map>
#include <unordered_set>

#include "geneatlas/core/error.h"

namespace geneatlas::mesh {
namespace {

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
         static_cast<std::uint32_t>(b);
}

using Corners = std::array<Vec2, 4>;
using Triangle = std::array<Vec2, 3>;

Corners corners_of(const QuadMesh& mesh, int q) {
  const Quad& v = mesh.quads[q];
  return {mesh.vertex(v[0]), mesh.vertex(v[1]), mesh.vertex(v[2]), mesh.vertex(v[3])};
}

int sign(double x) { return (x > 0) - (x < 0); }

// Whether segments pq and rs share a point (touching and collinear overlap included).
bool segments_meet(const Vec2& p, const Vec2& q, const Vec2& r, const Vec2& s) {
  const int d1 = sign(cross(p, q, r)), d2 = sign(cross(p, q, s));
  const int d3 = sign(cross(r, s, p)), d4 = sign(cross(r, s, q));
  if (d1 * d2 < 0 && d3 * d4 < 0) return true;
  const auto on_segment = [](const Vec2& a, const Vec2& b, const Vec2& x) {
    return std::min(a.x(), b.x()) <= x.x() && x.x() <= std::max(a.x(), b.x()) && std::min(a.y(), b.y()) <= x.y() &&
           x.y() <= std::max(a.y(), b.y());
  };
  return (d1 == 0 && on_segment(p, q, r)) || (d2 == 0 && on_segment(p, q, s)) || (d3 == 0 && on_segment(r, s, p)) ||
         (d4 == 0 && on_segment(r, s, q));
}

// Two counter-clockwise triangles covering a simple counter-clockwise quad: split along
// the diagonal from its reflex corner, if it has one (that diagonal lies inside).
std::array<Triangle, 2> triangles_of(const Corners& c) {
  int r = 0;
  for (int i = 0; i < 4; ++i)
    if (cross(c[(i + 3) % 4], c[i], c[(i + 1) % 4]) < 0) r = i;
  const auto at = [&](int k) { return c[(r + k) % 4]; };
  return {Triangle{at(0), at(1), at(2)}, Triangle{at(0), at(2), at(3)}};
}

// Area of the intersection of two counter-clockwise triangles (Sutherland-Hodgman).
double overlap_area(const Triangle& a, const Triangle& b) {
  std::vector<Vec2> polygon(a.begin(), a.end()), next;
  for (int e = 0; e < 3 && !polygon.empty(); ++e) {
    const Vec2& p = b[e];
    const Vec2& q = b[(e + 1) % 3];
    next.clear();
    for (std::size_t i = 0; i < polygon.size(); ++i) {
      const Vec2& x = polygon[i];
      const Vec2& y = polygon[(i + 1) % polygon.size()];
      const double cx = cross(p, q, x), cy = cross(p, q, y);
      if (cx >= 0) next.push_back(x);
      if ((cx > 0 && cy < 0) || (cx < 0 && cy > 0)) next.push_back(x + (y - x) * (cx / (cx - cy)));
    }
    polygon.swap(next);
  }
  double area = 0;
  for (std::size_t i = 0; i + 2 < polygon.size(); ++i) area += 0.5 * cross(polygon[0], polygon[i + 1], polygon[i + 2]);
  return area;
}

}  // namespace

std::vector<std::pair<int, int>> overlapping_quads(const QuadMesh& mesh, double max_relative_overlap) {
  const int n = mesh.num_quads();
  std::vector<std::pair<int, int>> found;
  if (n == 0) return found;
  std::vector<Corners> corners(n);
  Eigen::AlignedBox2d all;
  std::vector<Eigen::AlignedBox2d> boxes(n);
  std::vector<double> areas(n);
  for (int q = 0; q < n; ++q) {
    corners[q] = corners_of(mesh, q);
    for (const Vec2& c : corners[q]) boxes[q].extend(c);
    all.extend(boxes[q]);
    areas[q] = signed_quad_area(corners[q][0], corners[q][1], corners[q][2], corners[q][3]);
  }
  // The clipping needs counter-clockwise simple quads; others are refused for that anyway.
  const auto usable = [&](int q) { return areas[q] > 0 && is_simple_quad(corners[q]); };
  if (!(all.volume() > 0)) return found;
  const double cell = std::sqrt(all.volume() / n);
  const auto cells_across = [&](int axis) {
    return static_cast<int>(std::clamp(std::ceil(all.sizes()[axis] / cell), 1.0, static_cast<double>(n)));
  };
  int nx = cells_across(0), ny = cells_across(1);
  while (static_cast<std::int64_t>(nx) * ny > 4 * static_cast<std::int64_t>(n) + 16)
    (nx > ny ? nx : ny) = std::max(1, (nx > ny ? nx : ny) / 2);
  const auto cell_of = [&](double v, int axis, int count) {
    return std::clamp(static_cast<int>((v - all.min()[axis]) / all.sizes()[axis] * count), 0, count - 1);
  };
  std::vector<std::vector<int>> grid(static_cast<std::size_t>(nx) * ny);
  for (int q = 0; q < n; ++q)
    for (int y = cell_of(boxes[q].min().y(), 1, ny); y <= cell_of(boxes[q].max().y(), 1, ny); ++y)
      for (int x = cell_of(boxes[q].min().x(), 0, nx); x <= cell_of(boxes[q].max().x(), 0, nx); ++x)
        grid[static_cast<std::size_t>(y) * nx + x].push_back(q);
  std::unordered_set<std::uint64_t> tested;
  for (const auto& members : grid)
    for (std::size_t i = 0; i < members.size(); ++i)
      for (std::size_t j = i + 1; j < members.size(); ++j) {
        const int a = members[i], b = members[j];
        const Eigen::AlignedBox2d common = boxes[a].intersection(boxes[b]);
        if (common.isEmpty() || common.volume() == 0 || !usable(a) || !usable(b)) continue;
        if (!tested.insert(edge_key(a, b)).second) continue;
        double area = 0;
        for (const Triangle& s : triangles_of(corners[a]))
          for (const Triangle& t : triangles_of(corners[b])) area += overlap_area(s, t);
        if (area > max_relative_overlap * std::min(areas[a], areas[b])) found.emplace_back(std::min(a, b), std::max(a, b));
      }
  std::sort(found.begin(), found.end());
  return found;
}

bool is_simple_quad(const std::array<Vec2, 4>& c) {
  return !segments_meet(c[0], c[1], c[2], c[3]) && !segments_meet(c[1], c[2], c[3], c[0]);
}

EdgeTopology build_edge_topology(const QuadMesh& mesh) {
  const int nv = mesh.num_vertices();
  EdgeTopology topo;
  topo.quad_edges.resize(mesh.quads.size());
  std::unordered_map<std::uint64_t, int> edge_index;
  edge_index.reserve(mesh.quads.size() * 2);
  // Direction (a -> b) in which the first quad traverses each edge.
  std::vector<EdgePair> first_direction;

  for (int q = 0; q < mesh.num_quads(); ++q) {
    const Quad& quad = mesh.quads[q];
    for (int i = 0; i < 4; ++i) {
      if (quad[i] < 0 || quad[i] >= nv)
        throw Error(fmt::format("quad {} has vertex index {} outside [0, {})", q, quad[i], nv));
      for (int j = 0; j < i; ++j)
        if (quad[i] == quad[j])
          throw Error(fmt::format("quad {} repeats vertex {}", q, quad[i]));
    }
    for (int i = 0; i < 4; ++i) {
      const int a = quad[i], b = quad[(i + 1) % 4];
      auto [it, inserted] = edge_index.try_emplace(edge_key(a, b), static_cast<int>(topo.edges.size()));
      const int e = it->second;
      if (inserted) {
        topo.edges.push_back({std::min(a, b), std::max(a, b)});
        topo.edge_quads.push_back({q, -1});
        first_direction.push_back({a, b});
      } else {
        if (topo.edge_quads[e][1] >= 0)
          throw Error(fmt::format("edge ({}, {}) is shared by more than two quads ({}, {}, {}): "
                                  "the mesh is non-manifold",
                                  a, b, topo.edge_quads[e][0], topo.edge_quads[e][1], q));
        if (first_direction[e][0] == a)
          throw Error(fmt::format("quads {} and {} traverse edge ({}, {}) in the same direction: "
                                  "inconsistent orientation",
                                  topo.edge_quads[e][0], q, a, b));
        topo.edge_quads[e][1] = q;
      }
      topo.quad_edges[q][i] = e;
    }
  }

  topo.edge_is_crease.assign(topo.edges.size(), 0);
  for (std::size_t c = 0; c < mesh.crease_edges.size(); ++c) {
    const auto [a, b] = mesh.crease_edges[c];
    if (a < 0 || a >= nv || b < 0 || b >= nv)
      throw Error(fmt::format("crease edge {} ({}, {}) has a vertex index outside [0, {})", c, a,
                              b, nv));
    auto it = edge_index.find(edge_key(a, b));
    if (it == edge_index.end())
      throw Error(fmt::format("crease edge {} ({}, {}) is not an edge of any quad", c, a, b));
    topo.edge_is_crease[it->second] = 1;
  }
  return topo;
}

void validate(const QuadMesh& mesh, const ValidationOptions& options) {
  const int nv = mesh.num_vertices();
  if (mesh.quads.empty()) throw Error("the mesh has no quads");
  if (mesh.quad_regions.size() != mesh.quads.size())
    throw Error(fmt::format("quad_regions has {} entries but there are {} quads",
                            mesh.quad_regions.size(), mesh.quads.size()));
  for (int i = 0; i < nv; ++i)
    if (!std::isfinite(mesh.vertices(i, 0)) || !std::isfinite(mesh.vertices(i, 1)))
      throw Error(fmt::format("vertex {} has a non-finite position", i));
  for (std::size_t c = 0; c < mesh.crease_vertices.size(); ++c)
    if (mesh.crease_vertices[c] < 0 || mesh.crease_vertices[c] >= nv)
      throw Error(fmt::format("crease vertex {} has index {} outside [0, {})", c,
                              mesh.crease_vertices[c], nv));

  const EdgeTopology topo = build_edge_topology(mesh);

  double total_area = 0;
  std::vector<double> areas(mesh.quads.size());
  for (int q = 0; q < mesh.num_quads(); ++q) {
    const Quad& v = mesh.quads[q];
    areas[q] = signed_quad_area(mesh.vertex(v[0]), mesh.vertex(v[1]), mesh.vertex(v[2]),
                                mesh.vertex(v[3]));
    total_area += std::abs(areas[q]);
  }
  const double min_area = options.min_relative_area * total_area / mesh.num_quads();
  for (int q = 0; q < mesh.num_quads(); ++q) {
    if (std::abs(areas[q]) <= min_area)
      throw Error(fmt::format("quad {} is degenerate (area {:.3g})", q, areas[q]));
    if (areas[q] < 0)
      throw Error(fmt::format("quad {} is inverted: its corners run clockwise (signed area {:.3g})",
                              q, areas[q]));
  }
  for (int q = 0; q < mesh.num_quads(); ++q)
    if (!is_simple_quad(corners_of(mesh, q)))
      throw Error(fmt::format("quad {} crosses itself: two of its opposite edges meet", q));
  if (const auto overlaps = overlapping_quads(mesh, options.max_relative_overlap); !overlaps.empty())
    throw Error(fmt::format("quads {} and {} overlap: the mesh covers part of the plane twice", overlaps[0].first,
                            overlaps[0].second));

  for (std::size_t e = 0; e < topo.edges.size(); ++e) {
    const auto [a, b] = topo.edges[e];
    const auto [q0, q1] = topo.edge_quads[e];
    if (topo.edge_is_crease[e]) continue;
    if (q1 < 0)
      throw Error(fmt::format("boundary edge ({}, {}) of quad {} is not a crease edge", a, b, q0));
    if (mesh.quad_regions[q0] != mesh.quad_regions[q1])
      throw Error(fmt::format("edge ({}, {}) separates quad {} (region {}) from quad {} (region {}) "
                              "but is not a crease edge",
                              a, b, q0, mesh.quad_regions[q0], q1, mesh.quad_regions[q1]));
  }

  if (!options.known_region_ids.empty()) {
    std::unordered_set<int> known(options.known_region_ids.begin(), options.known_region_ids.end());
    for (int q = 0; q < mesh.num_quads(); ++q)
      if (!known.contains(mesh.quad_regions[q]))
        throw Error(fmt::format("quad {} has region id {}, which the region table does not define",
                                q, mesh.quad_regions[q]));
  }
}

}  // namespace geneatlas::mesh
