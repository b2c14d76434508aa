#pragma once
// Named edge-case shapes for subdivision tests (cf. OpenSubdiv regression/shapes), built
// from plain arrays. Every shape is a valid atlas mesh: counter-clockwise quads, boundary
// edges creased, region changes only across crease edges.
#include <string>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/mesh/quad_mesh.h"

namespace geneatlas::test {

// A shape with the name that test messages print.
struct NamedMesh {
  std::string name;
  mesh::QuadMesh mesh;
};

// nx x ny unit grid of quads over [0,nx] x [0,ny]; boundary creased, corners tagged as
// crease vertices, one region.
mesh::QuadMesh grid(int nx, int ny);
int grid_vertex(int nx, int i, int j);  // vertex at column i, row j

// Grid split by a vertical crease at column `at`: region 0 left, region 1 right. The
// crease's ends on the boundary are crease vertices.
mesh::QuadMesh single_crease(int nx, int ny, int at);

// Three regions meeting at a T-junction crease vertex in the middle of a grid: a vertical
// crease from the bottom to the centre, and a horizontal one across the whole grid.
mesh::QuadMesh t_junction(int n);

// The paper's figure 4: three quads around a valence-3 centre, eight crease edges (the
// six boundary edges and two internal ones through the centre) and one crease vertex
// (the centre). Two regions: one quad, and the other two.
mesh::QuadMesh figure4();

// A disc-like patch with one interior vertex of the given valence (3, 5, 6 ...): `valence`
// quads fanned around it, each subdivided into a 2x2 block of smaller quads so that the
// extraordinary vertex is interior and surrounded by regular ones. One region; the outer
// ring is creased and its `valence` outermost tips are crease vertices.
mesh::QuadMesh extraordinary(int valence);

// A grid whose region 1 (the right half of the top rows) touches the outer boundary.
mesh::QuadMesh region_touching_boundary(int n);

// A 20 x 10 grid (200 quads) with a crease network of every kind: a crease across the
// whole grid (row 5), two that end on it in T-junctions (column 7 below, column 14
// above), a closed island loop (columns 9..12, rows 1..3) with one crease vertex, and an
// open crease inside region 2 whose ends are crease vertices. Regions: 0 bottom left,
// 1 bottom right, 2 top left, 3 top right, 4 the island. Every vertex where creases end,
// meet or reach the boundary is a crease vertex.
mesh::QuadMesh crease_network();

// The mesh with every vertex moved by a pseudo-random offset in [-amount, amount]^2
// (deterministic for a seed), so that tests do not pass only on a regular grid.
mesh::QuadMesh jittered(mesh::QuadMesh mesh, double amount, unsigned seed);

// The mesh with every vertex where crease curves end, meet or reach the outer boundary
// (a crease-edge count other than 0 or 2) added to crease_vertices. The paper's rule moves
// such a vertex to the centroid of its crease-edge midpoints; OpenSubdiv treats it as a
// dart (one crease edge) or a corner (three or more), and a crease curve interpolates it
// only when it is a crease vertex.
mesh::QuadMesh with_crease_junctions_tagged(mesh::QuadMesh mesh);

// Wraps a mesh into an atlas with a region table for every region id it uses.
atlas::Atlas as_atlas(mesh::QuadMesh mesh, const std::string& name = "test");

}  // namespace geneatlas::test
