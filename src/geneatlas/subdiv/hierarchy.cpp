#include "geneatlas/subdiv/hierarchy.h"

#include <algorithm>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::subdiv {
namespace {

// Compressed rows: row r holds (cols[i], vals[i]) for i in [offsets[r], offsets[r+1]).
struct Csr {
  std::vector<int> offsets{0};
  std::vector<int> cols;
  std::vector<double> vals;
  int rows() const { return static_cast<int>(offsets.size()) - 1; }
};

Level level_zero(const mesh::QuadMesh& m0) {
  const mesh::EdgeTopology topo = mesh::build_edge_topology(m0);
  if (m0.quad_regions.size() != m0.quads.size())
    throw Error(fmt::format("quad_regions has {} entries but there are {} quads",
                            m0.quad_regions.size(), m0.quads.size()));
  Level level;
  level.num_vertices = m0.num_vertices();
  level.quads = m0.quads;
  level.quad_edges = topo.quad_edges;
  level.edges = topo.edges;
  level.edge_is_crease = topo.edge_is_crease;
  level.quad_regions = m0.quad_regions;
  std::vector<std::uint8_t> is_corner(level.num_vertices, 0);
  for (int v : m0.crease_vertices) {
    if (v < 0 || v >= level.num_vertices)
      throw Error(fmt::format("crease vertex {} is outside [0, {})", v, level.num_vertices));
    is_corner[v] = 1;
  }
  std::vector<int> crease_count(level.num_vertices, 0);
  for (int e = 0; e < level.num_edges(); ++e)
    if (level.edge_is_crease[e]) {
      ++crease_count[level.edges[e][0]];
      ++crease_count[level.edges[e][1]];
    }
  level.vertex_rules.resize(level.num_vertices);
  for (int v = 0; v < level.num_vertices; ++v)
    level.vertex_rules[v] = vertex_rule(is_corner[v] != 0, crease_count[v]);
  return level;
}

Level refine_topology(const Level& parent) {
  const int nv = parent.num_vertices, ne = parent.num_edges(), nf = parent.num_quads();
  Level child;
  child.num_vertices = nv + ne + nf;
  child.edges.resize(2 * ne + 4 * nf);
  child.edge_is_crease.assign(child.edges.size(), 0);
  for (int e = 0; e < ne; ++e) {
    const int mid = nv + e;
    child.edges[2 * e] = {parent.edges[e][0], mid};
    child.edges[2 * e + 1] = {mid, parent.edges[e][1]};
    child.edge_is_crease[2 * e] = child.edge_is_crease[2 * e + 1] = parent.edge_is_crease[e];
  }
  child.quads.resize(4 * nf);
  child.quad_edges.resize(4 * nf);
  child.quad_regions.resize(4 * nf);
  for (int f = 0; f < nf; ++f) {
    const int centroid = nv + ne + f;
    for (int i = 0; i < 4; ++i) {
      const int prev = (i + 3) % 4;
      const int vi = parent.quads[f][i];
      const int ei = parent.quad_edges[f][i], eprev = parent.quad_edges[f][prev];
      child.edges[2 * ne + 4 * f + i] = {nv + ei, centroid};
      const int half_i = parent.edges[ei][0] == vi ? 2 * ei : 2 * ei + 1;
      const int half_prev = parent.edges[eprev][0] == vi ? 2 * eprev : 2 * eprev + 1;
      const int q = 4 * f + i;
      child.quads[q] = {vi, nv + ei, centroid, nv + eprev};
      child.quad_edges[q] = {half_i, 2 * ne + 4 * f + i, 2 * ne + 4 * f + prev, half_prev};
      child.quad_regions[q] = parent.quad_regions[f];
    }
  }
  std::vector<int> crease_count(child.num_vertices, 0);
  for (int e = 0; e < child.num_edges(); ++e)
    if (child.edge_is_crease[e]) {
      ++crease_count[child.edges[e][0]];
      ++crease_count[child.edges[e][1]];
    }
  child.vertex_rules.resize(child.num_vertices);
  for (int v = 0; v < child.num_vertices; ++v) {
    const bool corner = v < nv && parent.vertex_rules[v] == VertexRule::kCorner;
    child.vertex_rules[v] = vertex_rule(corner, crease_count[v]);
  }
  return child;
}

// Writes into `out` the level-j vertex weights of bilinear vertex u of level j+1.
template <class Emit>
void expand_bilinear(const Level& parent, int u, double weight, Emit&& emit) {
  const int nv = parent.num_vertices, ne = parent.num_edges();
  if (u < nv) {
    emit(u, weight);
  } else if (u < nv + ne) {
    const auto [a, b] = parent.edges[u - nv];
    emit(a, 0.5 * weight);
    emit(b, 0.5 * weight);
  } else {
    for (int c : parent.quads[u - nv - ne]) emit(c, 0.25 * weight);
  }
}

// Vertex -> incident items (quads or crease edges) of a level, as compressed rows.
template <class ForEachIncidence>
std::pair<std::vector<int>, std::vector<int>> incidence(int num_vertices, int num_items,
                                                        ForEachIncidence&& for_each) {
  std::vector<int> offsets(num_vertices + 1, 0);
  for (int item = 0; item < num_items; ++item) for_each(item, [&](int v) { ++offsets[v + 1]; });
  for (int v = 0; v < num_vertices; ++v) offsets[v + 1] += offsets[v];
  std::vector<int> items(offsets.back());
  std::vector<int> fill(offsets.begin(), offsets.end() - 1);
  for (int item = 0; item < num_items; ++item)
    for_each(item, [&](int v) { items[fill[v]++] = item; });
  return {std::move(offsets), std::move(items)};
}

// One subdivision round as sparse rows over the parent level's vertices.
Csr one_step_stencils(const Level& parent, const Level& child) {
  auto [quad_offsets, vertex_quads] =
      incidence(child.num_vertices, child.num_quads(), [&](int q, auto&& add) {
        for (int c : child.quads[q]) add(c);
      });
  auto [crease_offsets, vertex_creases] =
      incidence(child.num_vertices, child.num_edges(), [&](int e, auto&& add) {
        if (child.edge_is_crease[e]) {
          add(child.edges[e][0]);
          add(child.edges[e][1]);
        }
      });

  Csr step;
  step.offsets.reserve(child.num_vertices + 1);
  step.cols.reserve(static_cast<std::size_t>(child.num_vertices) * 9);
  step.vals.reserve(step.cols.capacity());
  std::vector<std::pair<int, double>> row;
  auto emit = [&row](int col, double w) {
    for (auto& entry : row)
      if (entry.first == col) {
        entry.second += w;
        return;
      }
    row.emplace_back(col, w);
  };
  for (int v = 0; v < child.num_vertices; ++v) {
    row.clear();
    // A vertex in no quad (only possible for an unused input vertex) stays where it is.
    const bool isolated = quad_offsets[v] == quad_offsets[v + 1];
    switch (isolated ? VertexRule::kCorner : child.vertex_rules[v]) {
      case VertexRule::kCorner:
        emit(v, 1.0);
        break;
      case VertexRule::kCrease: {
        const int begin = crease_offsets[v], end = crease_offsets[v + 1];
        const double w = 0.5 / (end - begin);
        for (int i = begin; i < end; ++i) {
          const auto [a, b] = child.edges[vertex_creases[i]];
          expand_bilinear(parent, a, w, emit);
          expand_bilinear(parent, b, w, emit);
        }
        break;
      }
      case VertexRule::kSmooth: {
        const int begin = quad_offsets[v], end = quad_offsets[v + 1];
        const double w = 0.25 / (end - begin);
        for (int i = begin; i < end; ++i)
          for (int c : child.quads[vertex_quads[i]]) expand_bilinear(parent, c, w, emit);
        break;
      }
    }
    std::sort(row.begin(), row.end());
    for (const auto& [col, w] : row) {
      step.cols.push_back(col);
      step.vals.push_back(w);
    }
    step.offsets.push_back(static_cast<int>(step.cols.size()));
  }
  return step;
}

// (step * stencils): rows of the child level over level-0 vertices.
Csr compose(const Csr& step, const Csr& stencils, int num_level0_vertices) {
  Csr out;
  out.offsets.reserve(step.rows() + 1);
  out.cols.reserve(static_cast<std::size_t>(step.rows()) * 16);
  out.vals.reserve(out.cols.capacity());
  std::vector<double> accumulator(num_level0_vertices, 0.0);
  std::vector<std::uint8_t> touched(num_level0_vertices, 0);
  std::vector<int> columns;
  for (int r = 0; r < step.rows(); ++r) {
    columns.clear();
    for (int i = step.offsets[r]; i < step.offsets[r + 1]; ++i) {
      const int src = step.cols[i];
      const double w = step.vals[i];
      for (int j = stencils.offsets[src]; j < stencils.offsets[src + 1]; ++j) {
        const int col = stencils.cols[j];
        accumulator[col] += w * stencils.vals[j];
        if (!touched[col]) {
          touched[col] = 1;
          columns.push_back(col);
        }
      }
    }
    std::sort(columns.begin(), columns.end());
    for (int col : columns) {
      out.cols.push_back(col);
      out.vals.push_back(accumulator[col]);
      accumulator[col] = 0.0;
      touched[col] = 0;
    }
    out.offsets.push_back(static_cast<int>(out.cols.size()));
  }
  return out;
}

}  // namespace

Hierarchy::Hierarchy(const mesh::QuadMesh& m0, int max_level) {
  if (max_level < 0 || max_level > 8)
    throw Error(fmt::format("subdivision level {} is outside [0, 8]", max_level));
  levels_.reserve(max_level + 1);
  levels_.push_back(level_zero(m0));
  for (int k = 1; k <= max_level; ++k) levels_.push_back(refine_topology(levels_.back()));
}

Positions Hierarchy::refine_once(const Positions& p, int j) const {
  const Level& parent = level(j);
  const Level& child = level(j + 1);
  GENEATLAS_ASSERT(p.rows() == parent.num_vertices, "positions do not match the level");
  const int nv = parent.num_vertices, ne = parent.num_edges();

  Positions bilinear(child.num_vertices, 2);
  bilinear.topRows(nv) = p;
  for (int e = 0; e < ne; ++e)
    bilinear.row(nv + e) = 0.5 * (p.row(parent.edges[e][0]) + p.row(parent.edges[e][1]));
  for (int f = 0; f < parent.num_quads(); ++f) {
    const auto& q = parent.quads[f];
    bilinear.row(nv + ne + f) = 0.25 * (p.row(q[0]) + p.row(q[1]) + p.row(q[2]) + p.row(q[3]));
  }

  Positions sum = Positions::Zero(child.num_vertices, 2);
  std::vector<int> count(child.num_vertices, 0);
  for (const auto& q : child.quads) {
    const Eigen::RowVector2d centroid =
        0.25 * (bilinear.row(q[0]) + bilinear.row(q[1]) + bilinear.row(q[2]) + bilinear.row(q[3]));
    for (int c : q)
      if (child.vertex_rules[c] == VertexRule::kSmooth) {
        sum.row(c) += centroid;
        ++count[c];
      }
  }
  for (int e = 0; e < child.num_edges(); ++e) {
    if (!child.edge_is_crease[e]) continue;
    const auto [a, b] = child.edges[e];
    const Eigen::RowVector2d midpoint = 0.5 * (bilinear.row(a) + bilinear.row(b));
    for (int v : {a, b})
      if (child.vertex_rules[v] == VertexRule::kCrease) {
        sum.row(v) += midpoint;
        ++count[v];
      }
  }
  for (int v = 0; v < child.num_vertices; ++v)
    if (child.vertex_rules[v] != VertexRule::kCorner && count[v] > 0)
      bilinear.row(v) = sum.row(v) / count[v];
  return bilinear;
}

Positions Hierarchy::positions(const Positions& level0, int k) const {
  if (k < 0 || k > max_level())
    throw Error(fmt::format("level {} is outside the hierarchy's levels [0, {}]", k, max_level()));
  Positions p = level0;
  for (int j = 0; j < k; ++j) p = refine_once(p, j);
  return p;
}

SparseMatrix Hierarchy::subdivision_matrix(int k) const {
  if (k < 0 || k > max_level())
    throw Error(fmt::format("level {} is outside the hierarchy's levels [0, {}]", k, max_level()));
  const int n0 = level(0).num_vertices;
  Csr stencils;
  for (int v = 0; v < n0; ++v) {
    stencils.cols.push_back(v);
    stencils.vals.push_back(1.0);
    stencils.offsets.push_back(v + 1);
  }
  for (int j = 0; j < k; ++j)
    stencils = compose(one_step_stencils(level(j), level(j + 1)), stencils, n0);
  return Eigen::Map<const SparseMatrix>(stencils.rows(), n0, static_cast<int>(stencils.cols.size()),
                                        stencils.offsets.data(), stencils.cols.data(),
                                        stencils.vals.data());
}

std::array<Vec2, 4> Hierarchy::quad_corners(const Positions& level_k, int k, int q) const {
  const auto& quad = level(k).quads.at(q);
  return {level_k.row(quad[0]).transpose(), level_k.row(quad[1]).transpose(),
          level_k.row(quad[2]).transpose(), level_k.row(quad[3]).transpose()};
}

}  // namespace geneatlas::subdiv
