#include "ellipse_atlas.h"

#include <cmath>
#include <map>
#include <utility>

namespace geneatlas::test {

atlas::Atlas ellipse_atlas(double length_um, double height_um, int n) {
  const int nx = 2 * n, ny = n;
  mesh::QuadMesh m;
  m.vertices.resize((nx + 1) * (ny + 1), 2);
  auto vertex = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      // Square [-1, 1]^2 to disc (elliptical grid mapping), then to the ellipse.
      const double u = -1 + 2.0 * i / nx, v = -1 + 2.0 * j / ny;
      m.vertices(vertex(i, j), 0) = 0.5 * length_um * u * std::sqrt(1 - 0.5 * v * v);
      m.vertices(vertex(i, j), 1) = 0.5 * height_um * v * std::sqrt(1 - 0.5 * u * u);
    }
  enum { kCortex = 1, kOlf, kCb, kVs, kFibres, kStr, kTh, kMy };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double u = -1 + 2.0 * (i + 0.5) / nx, v = -1 + 2.0 * (j + 0.5) / ny;
      int region;
      if (u < -0.6) region = kOlf;
      else if (u > 0.45) region = v > -0.3 ? kCb : kMy;
      else if (v > 0.6) region = kCortex;
      else if (v > 0.4) region = kFibres;
      else if (std::abs(u - 0.05) < 0.1 && std::abs(v - 0.0) < 0.2) region = kVs;
      else region = u < -0.1 ? kStr : kTh;
      m.quads.push_back({vertex(i, j), vertex(i + 1, j), vertex(i + 1, j + 1), vertex(i, j + 1)});
      m.quad_regions.push_back(region);
    }
  // Creases: boundary edges and edges between regions.
  std::map<std::pair<int, int>, std::vector<int>> edge_quads;
  for (int q = 0; q < m.num_quads(); ++q)
    for (int c = 0; c < 4; ++c) {
      const int a = m.quads[q][c], b = m.quads[q][(c + 1) % 4];
      edge_quads[{std::min(a, b), std::max(a, b)}].push_back(q);
    }
  std::vector<int> crease_count(m.num_vertices(), 0);
  for (const auto& [edge, quads] : edge_quads)
    if (quads.size() == 1 || m.quad_regions[quads[0]] != m.quad_regions[quads[1]]) {
      m.crease_edges.push_back({edge.first, edge.second});
      ++crease_count[edge.first];
      ++crease_count[edge.second];
    }
  for (int v = 0; v < m.num_vertices(); ++v)
    if (crease_count[v] > 2) m.crease_vertices.push_back(v);

  atlas::Atlas a;
  a.name = "test ellipse";
  a.section = 6;
  const char* names[][3] = {{"Isocortex", "Isocortex", "#70ff71"}, {"OLF", "Olfactory areas", "#9ad2bd"},
                            {"CB", "Cerebellum", "#f0f080"},       {"VS", "ventricular systems", "#aaaaaa"},
                            {"fiber tracts", "fiber tracts", "#cccccc"}, {"STR", "Striatum", "#98d6f9"},
                            {"TH", "Thalamus", "#ff7080"},         {"MY", "Medulla", "#ff9bcd"}};
  for (int r = 0; r < 8; ++r) {
    atlas::Region region;
    region.id = r + 1;
    region.acronym = names[r][0];
    region.name = names[r][1];
    region.color = names[r][2];
    a.regions.push_back(region);
  }
  a.mesh = std::move(m);
  return a;
}

}  // namespace geneatlas::test
