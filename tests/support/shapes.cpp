#include "support/shapes.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include <fmt/format.h>

namespace geneatlas::test {
namespace {

void add_boundary_creases(mesh::QuadMesh& m) {
  const mesh::EdgeTopology topo = mesh::build_edge_topology(m);
  for (std::size_t e = 0; e < topo.edges.size(); ++e)
    if (topo.is_boundary(static_cast<int>(e))) m.crease_edges.push_back(topo.edges[e]);
}

}  // namespace

int grid_vertex(int nx, int i, int j) { return j * (nx + 1) + i; }

mesh::QuadMesh grid(int nx, int ny) {
  mesh::QuadMesh m;
  m.vertices.resize((nx + 1) * (ny + 1), 2);
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.vertices.row(grid_vertex(nx, i, j)) << i, j;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.quads.push_back({grid_vertex(nx, i, j), grid_vertex(nx, i + 1, j),
                         grid_vertex(nx, i + 1, j + 1), grid_vertex(nx, i, j + 1)});
      m.quad_regions.push_back(0);
    }
  add_boundary_creases(m);
  m.crease_vertices = {grid_vertex(nx, 0, 0), grid_vertex(nx, nx, 0), grid_vertex(nx, nx, ny),
                       grid_vertex(nx, 0, ny)};
  return m;
}

mesh::QuadMesh single_crease(int nx, int ny, int at) {
  mesh::QuadMesh m = grid(nx, ny);
  for (int q = 0; q < m.num_quads(); ++q) m.quad_regions[q] = (q % nx) < at ? 0 : 1;
  for (int j = 0; j < ny; ++j) m.crease_edges.push_back({grid_vertex(nx, at, j), grid_vertex(nx, at, j + 1)});
  m.crease_vertices.push_back(grid_vertex(nx, at, 0));
  m.crease_vertices.push_back(grid_vertex(nx, at, ny));
  return m;
}

mesh::QuadMesh t_junction(int n) {
  const int half = n / 2;
  mesh::QuadMesh m = grid(n, n);
  for (int q = 0; q < m.num_quads(); ++q) {
    const int i = q % n, j = q / n;
    m.quad_regions[q] = j >= half ? 2 : (i < half ? 0 : 1);
  }
  for (int i = 0; i < n; ++i) m.crease_edges.push_back({grid_vertex(n, i, half), grid_vertex(n, i + 1, half)});
  for (int j = 0; j < half; ++j) m.crease_edges.push_back({grid_vertex(n, half, j), grid_vertex(n, half, j + 1)});
  for (int v : {grid_vertex(n, 0, half), grid_vertex(n, n, half), grid_vertex(n, half, 0),
                grid_vertex(n, half, half)})
    m.crease_vertices.push_back(v);
  return m;
}

mesh::QuadMesh figure4() {
  // Centre 0, boundary hexagon 1..6 counter-clockwise; quads (0, 2k+1, 2k+2, 2k+3).
  mesh::QuadMesh m;
  m.vertices.resize(7, 2);
  m.vertices.row(0) << 0, 0;
  for (int k = 0; k < 6; ++k) {
    const double angle = M_PI / 2 + k * M_PI / 3;
    m.vertices.row(k + 1) << std::cos(angle), std::sin(angle);
  }
  for (int k = 0; k < 3; ++k) m.quads.push_back({0, 2 * k + 1, 2 * k + 2, (2 * k + 2) % 6 + 1});
  m.quad_regions = {0, 1, 1};
  for (int k = 0; k < 6; ++k) m.crease_edges.push_back({k + 1, (k + 1) % 6 + 1});
  m.crease_edges.push_back({0, 1});
  m.crease_edges.push_back({0, 3});
  m.crease_vertices = {0};
  return m;
}

mesh::QuadMesh extraordinary(int valence) {
  // `valence` kites around the origin; kite k has corners centre, spoke k, rim k, spoke k+1,
  // then each kite is split 2x2 so the centre's neighbours are regular.
  mesh::QuadMesh coarse;
  coarse.vertices.resize(1 + 2 * valence, 2);
  coarse.vertices.row(0) << 0, 0;
  for (int k = 0; k < valence; ++k) {
    const double a = 2 * M_PI * k / valence, b = 2 * M_PI * (k + 0.5) / valence;
    coarse.vertices.row(1 + 2 * k) << std::cos(a), std::sin(a);
    coarse.vertices.row(2 + 2 * k) << 1.6 * std::cos(b), 1.6 * std::sin(b);
  }
  for (int k = 0; k < valence; ++k)
    coarse.quads.push_back({0, 1 + 2 * k, 2 + 2 * k, 1 + 2 * ((k + 1) % valence)});
  coarse.quad_regions.assign(valence, 0);
  add_boundary_creases(coarse);
  // One bilinear split (no averaging) keeps the shape simple and makes the centre interior
  // with regular neighbours.
  const mesh::EdgeTopology topo = mesh::build_edge_topology(coarse);
  mesh::QuadMesh m;
  const int nv = coarse.num_vertices(), ne = static_cast<int>(topo.edges.size());
  m.vertices.resize(nv + ne + coarse.num_quads(), 2);
  m.vertices.topRows(nv) = coarse.vertices;
  for (int e = 0; e < ne; ++e)
    m.vertices.row(nv + e) = 0.5 * (coarse.vertices.row(topo.edges[e][0]) + coarse.vertices.row(topo.edges[e][1]));
  for (int f = 0; f < coarse.num_quads(); ++f) {
    const auto& q = coarse.quads[f];
    m.vertices.row(nv + ne + f) = 0.25 * (coarse.vertices.row(q[0]) + coarse.vertices.row(q[1]) +
                                          coarse.vertices.row(q[2]) + coarse.vertices.row(q[3]));
    for (int i = 0; i < 4; ++i)
      m.quads.push_back({q[i], nv + topo.quad_edges[f][i], nv + ne + f, nv + topo.quad_edges[f][(i + 3) % 4]});
  }
  m.quad_regions.assign(m.quads.size(), 0);
  add_boundary_creases(m);
  for (int k = 0; k < valence; ++k) m.crease_vertices.push_back(2 + 2 * k);  // rim tips
  return m;
}

mesh::QuadMesh region_touching_boundary(int n) {
  mesh::QuadMesh m = grid(n, n);
  const int half = n / 2;
  for (int q = 0; q < m.num_quads(); ++q) {
    const int i = q % n, j = q / n;
    m.quad_regions[q] = (i >= half && j >= half) ? 1 : 0;
  }
  for (int j = half; j < n; ++j) m.crease_edges.push_back({grid_vertex(n, half, j), grid_vertex(n, half, j + 1)});
  for (int i = half; i < n; ++i) m.crease_edges.push_back({grid_vertex(n, i, half), grid_vertex(n, i + 1, half)});
  for (int v : {grid_vertex(n, half, n), grid_vertex(n, n, half), grid_vertex(n, half, half)})
    m.crease_vertices.push_back(v);
  return m;
}

mesh::QuadMesh crease_network() {
  constexpr int nx = 20, ny = 10;
  mesh::QuadMesh m = grid(nx, ny);
  auto in_island = [](int i, int j) { return i >= 9 && i < 12 && j >= 1 && j < 3; };
  for (int q = 0; q < m.num_quads(); ++q) {
    const int i = q % nx, j = q / nx;
    if (in_island(i, j)) m.quad_regions[q] = 4;
    else if (j < 5) m.quad_regions[q] = i < 7 ? 0 : 1;
    else m.quad_regions[q] = i < 14 ? 2 : 3;
  }
  auto crease = [&](int i0, int j0, int i1, int j1) {
    m.crease_edges.push_back({grid_vertex(nx, i0, j0), grid_vertex(nx, i1, j1)});
  };
  for (int i = 0; i < nx; ++i) crease(i, 5, i + 1, 5);
  for (int j = 0; j < 5; ++j) crease(7, j, 7, j + 1);
  for (int j = 5; j < ny; ++j) crease(14, j, 14, j + 1);
  for (int i = 9; i < 12; ++i) {
    crease(i, 1, i + 1, 1);
    crease(i, 3, i + 1, 3);
  }
  for (int j = 1; j < 3; ++j) {
    crease(9, j, 9, j + 1);
    crease(12, j, 12, j + 1);
  }
  // Open crease inside region 2: (2,7)-(3,7)-(4,7)-(4,8)-(5,8).
  crease(2, 7, 3, 7);
  crease(3, 7, 4, 7);
  crease(4, 7, 4, 8);
  crease(4, 8, 5, 8);
  for (auto [i, j] : {std::pair{0, 5}, {20, 5}, {7, 0}, {7, 5}, {14, 5}, {14, 10}, {12, 3},
                      {2, 7}, {5, 8}})
    m.crease_vertices.push_back(grid_vertex(nx, i, j));
  return m;
}

mesh::QuadMesh jittered(mesh::QuadMesh mesh, double amount, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> offset(-amount, amount);
  for (int v = 0; v < mesh.num_vertices(); ++v)
    for (int c = 0; c < 2; ++c) mesh.vertices(v, c) += offset(random);
  return mesh;
}

mesh::QuadMesh with_crease_junctions_tagged(mesh::QuadMesh mesh) {
  const mesh::EdgeTopology topo = mesh::build_edge_topology(mesh);
  std::vector<int> crease_count(mesh.num_vertices(), 0);
  for (std::size_t e = 0; e < topo.edges.size(); ++e)
    if (topo.edge_is_crease[e])
      for (int v : topo.edges[e]) ++crease_count[v];
  std::vector<std::uint8_t> tagged(mesh.num_vertices(), 0);
  for (int v : mesh.crease_vertices) tagged[v] = 1;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    if (crease_count[v] != 0 && crease_count[v] != 2 && !tagged[v]) mesh.crease_vertices.push_back(v);
  return mesh;
}

atlas::Atlas as_atlas(mesh::QuadMesh mesh, const std::string& name) {
  atlas::Atlas a;
  a.name = name;
  const std::set<int> ids(mesh.quad_regions.begin(), mesh.quad_regions.end());
  static const char* colours[] = {"#e41a1c", "#377eb8", "#4daf4a", "#984ea3", "#ff7f00", "#ffff33"};
  for (int id : ids)
    a.regions.push_back({id, fmt::format("region {}", id), fmt::format("R{}", id), colours[id % 6], {}, {}});
  a.mesh = std::move(mesh);
  return a;
}

}  // namespace geneatlas::test
