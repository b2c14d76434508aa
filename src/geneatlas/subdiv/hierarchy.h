#pragma once
// Subdivision hierarchy of an atlas mesh M0: topology of every level 0..K, level-k
// positions, and the subdivision matrices S_k with P_k = S_k * P_0.
//
// Numbering at level j+1, from level j with nv vertices, ne edges and nf quads:
// - vertex v (< nv) is the old vertex v; vertex nv + e is the midpoint of edge e;
//   vertex nv + ne + f is the centroid of quad f. So level-0 vertex ids stay valid at
//   every level.
// - quad 4f + i is the child of quad f at its corner i, with corners
//   (v_i, m_i, c, m_{i-1}) (m_i the midpoint of edge i of f, c its centroid), so orientation
//   is kept and quad-tree order holds: the level-k descendants of level-0 quad q are
//   quads q * 4^k ... (q + 1) * 4^k - 1. Each child inherits its parent's region.
// - edge 2e runs from edges[e][0] to the midpoint, 2e + 1 from the midpoint to
//   edges[e][1]; edges 2ne + 4f + i join m_i to c. So the level-k descendants of level-0
//   edge e are edges e * 2^k + t, t = 0 .. 2^k - 1, in order from its first vertex.
#include <array>
#include <cstdint>
#include <vector>

#include "geneatlas/core/geometry.h"
#include "geneatlas/mesh/quad_mesh.h"
#include "geneatlas/subdiv/rules.h"

namespace geneatlas::subdiv {

struct Level {
  int num_vertices = 0;
  std::vector<mesh::Quad> quads;
  std::vector<std::array<int, 4>> quad_edges;  // edge from corner i to corner i+1
  std::vector<mesh::EdgePair> edges;           // level 0: {a < b}; finer: as numbered above
  std::vector<std::uint8_t> edge_is_crease;
  std::vector<int> quad_regions;
  std::vector<VertexRule> vertex_rules;

  int num_quads() const { return static_cast<int>(quads.size()); }
  int num_edges() const { return static_cast<int>(edges.size()); }
};

// Default limit on the memory of a hierarchy (estimated_bytes), checked before it is built.
inline constexpr std::uint64_t kMaxHierarchyBytes = 4'000'000'000;

class Hierarchy {
 public:
  // Validates the mesh topology (throws geneatlas::Error) and builds levels 0..max_level.
  // Throws geneatlas::Error before building anything when estimated_bytes exceeds
  // `max_bytes` (each level has four times the quads of the one before).
  Hierarchy(const mesh::QuadMesh& m0, int max_level, std::uint64_t max_bytes = kMaxHierarchyBytes);

  // Bytes the topology of levels 0..max_level of `m0` and one set of positions per level
  // take, from the counts of level 0 (within a few percent of the allocations).
  static std::uint64_t estimated_bytes(const mesh::QuadMesh& m0, int max_level);

  int max_level() const { return static_cast<int>(levels_.size()) - 1; }
  const Level& level(int k) const { return levels_.at(k); }

  // Positions of level j+1 from those of level j (one bilinear + averaging round).
  Positions refine_once(const Positions& level_j, int j) const;
  // Positions of level k from level-0 positions.
  Positions positions(const Positions& level0, int k) const;

  // S_k: num_vertices(k) x num_vertices(0), every row sums to one. Level 0 is identity.
  SparseMatrix subdivision_matrix(int k) const;

  // Level-k quads as corner positions, for rasterising and point-in-quad tests.
  // Returns the quad's corners (counter-clockwise) from level-k positions.
  std::array<Vec2, 4> quad_corners(const Positions& level_k, int k, int q) const;

 private:
  std::vector<Level> levels_;
};

}  // namespace geneatlas::subdiv
