#pragma once
// A planar quad mesh with crease tags and a region id per quad: the atlas's M0.
//
// Conventions (docs/formats.md):
// - Positions in the atlas frame: micrometres, x grows toward posterior, y toward dorsal
//   (anterior left, dorsal up, as in the usual sagittal views). y is up, so a quad whose
//   corners are listed counter-clockwise has positive signed area; every quad must be.
// - quads[q] lists four vertex ids; its edge i joins corner i to corner (i + 1) % 4.
// - crease_edges are unordered vertex pairs that are also mesh edges; every boundary edge
//   must be one. crease_vertices are vertex ids that subdivision keeps fixed.
// - quad_regions[q] is an id from the atlas's region table.
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "geneatlas/core/geometry.h"

namespace geneatlas::mesh {

using Quad = std::array<int, 4>;
using EdgePair = std::array<int, 2>;

struct QuadMesh {
  Positions vertices;
  std::vector<Quad> quads;
  std::vector<int> quad_regions;
  std::vector<EdgePair> crease_edges;
  std::vector<int> crease_vertices;

  int num_vertices() const { return static_cast<int>(vertices.rows()); }
  int num_quads() const { return static_cast<int>(quads.size()); }
  Vec2 vertex(int i) const { return vertices.row(i).transpose(); }
};

// The undirected edges of a quad mesh with their quad adjacency.
struct EdgeTopology {
  std::vector<EdgePair> edges;               // edges[e] = {a, b}, a < b
  std::vector<std::array<int, 4>> quad_edges;  // quad_edges[q][i]: edge from corner i to i+1
  std::vector<std::array<int, 2>> edge_quads;  // up to two quads per edge, -1 when absent
  std::vector<std::uint8_t> edge_is_crease;

  bool is_boundary(int e) const { return edge_quads[e][1] < 0; }
};

// Builds the edge list. Throws geneatlas::Error naming the element when a quad has an
// out-of-range or repeated vertex, an edge has more than two quads (non-manifold), two
// quads traverse a shared edge in the same direction (inconsistent orientation), or a
// crease edge is not an edge of the mesh.
EdgeTopology build_edge_topology(const QuadMesh& mesh);

struct ValidationOptions {
  // Region ids that the region table defines; empty means "do not check region ids".
  std::vector<int> known_region_ids;
  // A quad is degenerate when its area is below this fraction of the mean quad area.
  double min_relative_area = 1e-9;
  // Two quads overlap when their intersection exceeds this fraction of the smaller one's area.
  double max_relative_overlap = 1e-6;
};

// Whether a quad's corners (in order) form a simple polygon: no two opposite edges meet
// (a bow-tie's do, whatever its signed area).
bool is_simple_quad(const std::array<Vec2, 4>& corners);

// Every pair {a < b} of quads whose intersection exceeds `max_relative_overlap` times the
// smaller one's area, sorted; found through a uniform grid of about one quad per cell.
// Quads that share an edge or a corner overlap by rounding error only. Quads that are not
// counter-clockwise and simple are left out (validate refuses them before).
std::vector<std::pair<int, int>> overlapping_quads(const QuadMesh& mesh, double max_relative_overlap = 1e-6);

// Checks everything build_edge_topology checks plus: index ranges of crease edges and
// crease vertices, sizes of quad_regions, degenerate or inverted (clockwise) quads, quads
// that cross themselves (a bow-tie), quads that overlap others, boundary edges that are
// not crease edges, edges between quads of different regions that are not crease edges,
// unknown region ids. Throws geneatlas::Error with the first problem found.
void validate(const QuadMesh& mesh, const ValidationOptions& options = {});

}  // namespace geneatlas::mesh
