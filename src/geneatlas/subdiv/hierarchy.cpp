#include "geneatlas/subdiv/hierarchy.h"

#include <algorithm>
#include <tuple>
#include <utility>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::subdiv {
namespace {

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

// Vertex -> incident items of a level, as compressed rows. for_each(item, add) calls
// add(v) for every vertex v of the item.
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

// The quads on each side of every edge (-1 when absent).
std::vector<std::array<int, 2>> edge_faces(const Level& level) {
  std::vector<std::array<int, 2>> faces(level.num_edges(), {-1, -1});
  for (int f = 0; f < level.num_quads(); ++f)
    for (int e : level.quad_edges[f]) faces[e][faces[e][0] < 0 ? 0 : 1] = f;
  return faces;
}

// One round's weights: child vertex u of level j+1 as a combination of level-j vertices,
// bilinear subdivision and centroid averaging folded into one mask (the derivations are
// the comments of Hierarchy::refine_once). Entries may repeat a vertex.
class OneStepMasks {
 public:
  explicit OneStepMasks(const Level& parent, const Level& child)
      : parent_(parent), child_(child), faces_of_edge_(edge_faces(parent)) {
    std::tie(corner_offsets_, vertex_corners_) =
        incidence(parent.num_vertices, 4 * parent.num_quads(),
                  [&](int corner, auto&& add) { add(parent.quads[corner / 4][corner % 4]); });
    std::tie(crease_offsets_, vertex_creases_) =
        incidence(parent.num_vertices, parent.num_edges(), [&](int e, auto&& add) {
          if (parent.edge_is_crease[e]) {
            add(parent.edges[e][0]);
            add(parent.edges[e][1]);
          }
        });
  }

  template <class Emit>
  void mask(int u, Emit&& emit) const {
    const int nv = parent_.num_vertices, ne = parent_.num_edges();
    if (u >= nv + ne) {
      for (int c : parent_.quads[u - nv - ne]) emit(c, 0.25);
    } else if (u >= nv) {
      const int e = u - nv;
      const auto [a, b] = parent_.edges[e];
      if (parent_.edge_is_crease[e]) {
        emit(a, 0.5);
        emit(b, 0.5);
        return;
      }
      const auto [f0, f1] = faces_of_edge_[e];
      const double w = f1 < 0 ? 0.125 : 0.0625;
      emit(a, 0.25);
      emit(b, 0.25);
      for (int f : {f0, f1})
        if (f >= 0)
          for (int c : parent_.quads[f]) emit(c, w);
    } else {
      const int corners = corner_offsets_[u + 1] - corner_offsets_[u];
      const VertexRule rule = corners == 0 ? VertexRule::kCorner : child_.vertex_rules[u];
      if (rule == VertexRule::kCorner) {
        emit(u, 1.0);
      } else if (rule == VertexRule::kCrease) {
        const int begin = crease_offsets_[u], end = crease_offsets_[u + 1];
        const double w = 0.25 / (end - begin);
        emit(u, 0.75);
        for (int i = begin; i < end; ++i) {
          const auto [a, b] = parent_.edges[vertex_creases_[i]];
          emit(a == u ? b : a, w);
        }
      } else {
        const double w = 1.0 / (16 * corners);
        emit(u, 0.5);
        for (int i = corner_offsets_[u]; i < corner_offsets_[u + 1]; ++i) {
          const auto& q = parent_.quads[vertex_corners_[i] / 4];
          const int at = vertex_corners_[i] % 4;
          emit(q[at], w);
          emit(q[(at + 1) % 4], 3 * w);
          emit(q[(at + 2) % 4], w);
          emit(q[(at + 3) % 4], 3 * w);
        }
      }
    }
  }

 private:
  const Level& parent_;
  const Level& child_;
  std::vector<std::array<int, 2>> faces_of_edge_;
  std::vector<int> corner_offsets_, vertex_corners_;  // vertex -> 4 * quad + corner
  std::vector<int> crease_offsets_, vertex_creases_;  // vertex -> crease edges
};

// S_{j+1} = M_j S_j: each child vertex's one-step mask applied to the rows of S_j, written
// straight into the compressed storage of the result (no copy, rows in order).
SparseMatrix compose(const OneStepMasks& masks, int num_child_vertices, const SparseMatrix& stencils) {
  const int n0 = static_cast<int>(stencils.cols());
  SparseMatrix out(num_child_vertices, n0);
  // Row lengths converge to a fixed point; the parent's mean plus a margin rarely regrows.
  const double row_length = static_cast<double>(stencils.nonZeros()) / stencils.rows();
  out.reserve(static_cast<Eigen::Index>(num_child_vertices * (row_length + 2)));
  const int* offsets = stencils.outerIndexPtr();
  const int* cols = stencils.innerIndexPtr();
  const double* vals = stencils.valuePtr();
  std::vector<double> accumulator(n0, 0.0);
  std::vector<std::uint8_t> touched(n0, 0);
  std::vector<int> columns;
  auto add_row = [&](int src, double w) {
    for (int i = offsets[src]; i < offsets[src + 1]; ++i) {
      const int col = cols[i];
      accumulator[col] += w * vals[i];
      if (!touched[col]) {
        touched[col] = 1;
        columns.push_back(col);
      }
    }
  };
  // A mask names some vertices several times (a smooth vertex once per quad); merging them
  // first halves the rows of S_j that are expanded.
  std::vector<std::pair<int, double>> mask;
  auto add_to_mask = [&mask](int src, double w) {
    for (auto& entry : mask)
      if (entry.first == src) {
        entry.second += w;
        return;
      }
    mask.emplace_back(src, w);
  };
  for (int r = 0; r < num_child_vertices; ++r) {
    mask.clear();
    masks.mask(r, add_to_mask);
    columns.clear();
    for (const auto& [src, w] : mask) add_row(src, w);
    std::sort(columns.begin(), columns.end());
    out.startVec(r);
    for (int col : columns) {
      out.insertBack(r, col) = accumulator[col];
      accumulator[col] = 0.0;
      touched[col] = 0;
    }
  }
  out.finalize();
  return out;
}

}  // namespace

std::uint64_t Hierarchy::estimated_bytes(const mesh::QuadMesh& m0, int max_level) {
  // Level j+1 has nv + ne + nf vertices, 2 ne + 4 nf edges and 4 nf quads; a planar mesh
  // has at most about nv + nf edges (Euler), which stands for level 0's.
  double nv = m0.num_vertices(), nf = m0.num_quads(), ne = nv + nf, bytes = 0;
  for (int k = 0; k <= max_level; ++k) {
    bytes += nf * (sizeof(mesh::Quad) + sizeof(std::array<int, 4>) + sizeof(int)) +
             ne * (sizeof(mesh::EdgePair) + sizeof(std::uint8_t)) + nv * (sizeof(VertexRule) + 2 * sizeof(double));
    const double next_nv = nv + ne + nf, next_ne = 2 * ne + 4 * nf;
    nv = next_nv, ne = next_ne, nf *= 4;
  }
  return static_cast<std::uint64_t>(std::min(bytes, 1e19));
}

Hierarchy::Hierarchy(const mesh::QuadMesh& m0, int max_level, std::uint64_t max_bytes) {
  if (max_level < 0 || max_level > 8)
    throw Error(fmt::format("subdivision level {} is outside [0, 8]", max_level));
  if (const std::uint64_t bytes = estimated_bytes(m0, max_level); bytes > max_bytes)
    throw Error(fmt::format("level {} of a mesh of {} quads has {} quads and needs about {:.1f} GB, more than the "
                            "limit of {:.1f} GB; refused before subdividing",
                            max_level, m0.num_quads(), static_cast<std::uint64_t>(m0.num_quads()) << (2 * max_level),
                            bytes / 1e9, max_bytes / 1e9));
  levels_.reserve(max_level + 1);
  levels_.push_back(level_zero(m0));
  for (int k = 1; k <= max_level; ++k) levels_.push_back(refine_topology(levels_.back()));
}

// Bilinear subdivision and centroid averaging folded into one pass per kind of vertex
// (the same weights as OneStepMasks). With c the parent quad's centroid, m_i the midpoint of
// its edge i, and child quad i = (v_i, m_i, c, m_{i-1}):
// - a centroid vertex averages the centroids of its four child quads, which is c again;
// - a non-crease edge's midpoint averages the centroids of the two child quads it has in
//   each of its k quads; per quad they sum to m + c, so it moves to m/2 + mean(c)/2;
// - a smooth old vertex of valence n averages one child quad centroid per quad,
//   (v + m_i + c + m_{i-1})/4 = v/2 + (v_{i+1} + v_{i-1})/8 + c/4;
// - a vertex on k crease edges averages the midpoints (v + m)/2 of its crease children:
//   3v/4 + (sum of the other ends)/(4k); a crease edge's midpoint stays the midpoint.
Positions Hierarchy::refine_once(const Positions& p, int j) const {
  const Level& parent = level(j);
  const Level& child = level(j + 1);
  GENEATLAS_ASSERT(p.rows() == parent.num_vertices, "positions do not match the level");
  const int nv = parent.num_vertices, ne = parent.num_edges(), nf = parent.num_quads();
  // Old-vertex and midpoint rows first accumulate their sums (few large temporaries, as
  // fresh pages are costly).
  Positions out(child.num_vertices, 2);
  out.topRows(nv + ne).setZero();
  const double* in = p.data();
  double* o = out.data();
  double* sum_at_edge = o + 2 * nv;
  double* centroid = o + 2 * (nv + ne);
  std::vector<std::uint8_t> edge_quads(ne, 0);
  std::vector<int> vertex_count(nv, 0);

  for (int f = 0; f < nf; ++f) {
    const auto& q = parent.quads[f];
    const double cx = 0.25 * (in[2 * q[0]] + in[2 * q[1]] + in[2 * q[2]] + in[2 * q[3]]);
    const double cy = 0.25 * (in[2 * q[0] + 1] + in[2 * q[1] + 1] + in[2 * q[2] + 1] + in[2 * q[3] + 1]);
    centroid[2 * f] = cx;
    centroid[2 * f + 1] = cy;
    for (int i = 0; i < 4; ++i) {
      const int e = parent.quad_edges[f][i];
      if (!parent.edge_is_crease[e]) {
        sum_at_edge[2 * e] += cx;
        sum_at_edge[2 * e + 1] += cy;
        ++edge_quads[e];
      }
      const int v = q[i];
      if (child.vertex_rules[v] == VertexRule::kSmooth) {
        const int next = q[(i + 1) % 4], prev = q[(i + 3) % 4];
        o[2 * v] += 0.125 * (in[2 * next] + in[2 * prev]) + 0.25 * cx;
        o[2 * v + 1] += 0.125 * (in[2 * next + 1] + in[2 * prev + 1]) + 0.25 * cy;
        ++vertex_count[v];
      }
    }
  }
  for (int e = 0; e < ne; ++e) {
    const auto [a, b] = parent.edges[e];
    const double mx = 0.5 * (in[2 * a] + in[2 * b]), my = 0.5 * (in[2 * a + 1] + in[2 * b + 1]);
    double* m = sum_at_edge + 2 * e;
    if (parent.edge_is_crease[e]) {
      m[0] = mx;
      m[1] = my;
      for (const auto& [v, other] : {std::pair{a, b}, std::pair{b, a}})
        if (child.vertex_rules[v] == VertexRule::kCrease) {
          o[2 * v] += in[2 * other];
          o[2 * v + 1] += in[2 * other + 1];
          ++vertex_count[v];
        }
    } else {
      const double w = 0.5 / edge_quads[e];
      m[0] = 0.5 * mx + w * m[0];
      m[1] = 0.5 * my + w * m[1];
    }
  }
  for (int v = 0; v < nv; ++v) {
    const int n = vertex_count[v];
    double* out_v = o + 2 * v;
    const double* in_v = in + 2 * v;
    // A corner, or an unused input vertex (in no quad), stays where it is.
    if (n == 0) {
      out_v[0] = in_v[0];
      out_v[1] = in_v[1];
    } else if (child.vertex_rules[v] == VertexRule::kSmooth) {
      out_v[0] = 0.5 * in_v[0] + out_v[0] / n;
      out_v[1] = 0.5 * in_v[1] + out_v[1] / n;
    } else {
      out_v[0] = 0.75 * in_v[0] + 0.25 * out_v[0] / n;
      out_v[1] = 0.75 * in_v[1] + 0.25 * out_v[1] / n;
    }
  }
  return out;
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
  SparseMatrix stencils(n0, n0);
  stencils.setIdentity();
  for (int j = 0; j < k; ++j) {
    // swap: Eigen's SparseMatrix copies on assignment from a returned matrix.
    SparseMatrix next = compose(OneStepMasks(level(j), level(j + 1)), level(j + 1).num_vertices, stencils);
    stencils.swap(next);
  }
  return stencils;
}

std::array<Vec2, 4> Hierarchy::quad_corners(const Positions& level_k, int k, int q) const {
  const auto& quad = level(k).quads.at(q);
  return {level_k.row(quad[0]).transpose(), level_k.row(quad[1]).transpose(),
          level_k.row(quad[2]).transpose(), level_k.row(quad[3]).transpose()};
}

}  // namespace geneatlas::subdiv
