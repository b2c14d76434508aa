#include "geneatlas/mesh/quad_mesh.h"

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

}  // namespace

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
