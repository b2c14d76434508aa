// The paper's scheme against OpenSubdiv's Catmull-Clark.
//
// Where they agree: the paper factors a round into bilinear subdivision and centroid
// averaging (Warren & Weimer, ch. 7). For a smooth vertex v of valence n with neighbours
// e_i and quad centroids f_i, averaging the centroids of its n child quads
// (v, (v+e_i)/2, f_i, (v+e_{i-1})/2) gives
//     v' = v/2 + sum(e_i)/(4n) + sum(f_i)/(4n),
// while Catmull-Clark's vertex rule is
//     v' = (n-2)/n v + sum(e_i)/n^2 + sum(f_i)/n^2.
// They coincide exactly when n = 4; new edge and face vertices always have four child
// quads, so only old vertices of valence other than 4 differ (for n = 3: v/2 + .../12
// against v/3 + .../9). On a crease chain both rules are 3/4 v + (a + b)/8 for vertices
// and the midpoint for edges (OpenSubdiv's infinitely sharp crease), and both keep a
// crease vertex fixed (an infinitely sharp corner). They differ where a crease curve ends
// (OpenSubdiv: a dart, smooth rule) or where three or more crease edges meet (OpenSubdiv:
// a corner; the paper: centroid of the crease-edge midpoints), so the comparison tags
// those vertices as crease vertices on both sides. Boundary edges are crease edges in an
// atlas, which is OpenSubdiv's "boundary interpolation of edges only".
//
// So on meshes whose smooth vertices all have valence 4 the two must agree to rounding.
// Meshes with valence 3 or 5 are checked here only for where and by how much they differ;
// their correctness proof is against a literal reimplementation of the paper's rule
// (averaging_reference_test.cpp) and the crease-curve properties (curves_test.cpp).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "geneatlas/subdiv/hierarchy.h"
#include "subdiv/osd_reference.h"
#include "support/shapes.h"

namespace geneatlas::subdiv {
namespace {

namespace Far = OpenSubdiv::Far;

// OpenSubdiv's vertex id of each of our level-k vertices, k = 0 .. max level, found through
// the face-child correspondence. Our child quad 4f+i holds corner i of quad f and lists it
// first; OpenSubdiv's child face j holds corner j of its parent as its vertex j. So if our
// corner t of f is OpenSubdiv's vertex (t + r) % 4 of the matching face (rotation r, 0 at
// level 0), our child 4f+i is OpenSubdiv's child j = (i + r) % 4, with rotation j.
std::vector<std::vector<int>> map_vertices_to_osd(const Hierarchy& hierarchy,
                                                  const Far::TopologyRefiner& refiner) {
  const int max_level = hierarchy.max_level();
  std::vector<std::vector<int>> vertex_map(max_level + 1);
  std::vector<int> face_map(hierarchy.level(0).num_quads());
  for (int f = 0; f < hierarchy.level(0).num_quads(); ++f) face_map[f] = f;
  std::vector<int> rotation(hierarchy.level(0).num_quads(), 0);
  vertex_map[0].resize(hierarchy.level(0).num_vertices);
  for (int v = 0; v < hierarchy.level(0).num_vertices; ++v) vertex_map[0][v] = v;
  for (int j = 0; j < max_level; ++j) {
    const Far::TopologyLevel& osd_parent = refiner.GetLevel(j);
    const Far::TopologyLevel& osd_child = refiner.GetLevel(j + 1);
    const Level& child = hierarchy.level(j + 1);
    EXPECT_EQ(osd_child.GetNumVertices(), child.num_vertices) << "level " << j + 1;
    std::vector<int>& map = vertex_map[j + 1];
    map.assign(child.num_vertices, -1);
    std::vector<int> osd_used(osd_child.GetNumVertices(), 0);
    std::vector<int> child_faces(child.num_quads()), child_rotation(child.num_quads());
    for (int f = 0; f < hierarchy.level(j).num_quads(); ++f) {
      const auto osd_children = osd_parent.GetFaceChildFaces(face_map[f]);
      EXPECT_EQ(osd_children.size(), 4);
      for (int i = 0; i < 4; ++i) {
        const int j = (i + rotation[f]) % 4;
        child_faces[4 * f + i] = osd_children[j];
        child_rotation[4 * f + i] = j;
        const auto osd_corners = osd_child.GetFaceVertices(osd_children[j]);
        for (int t = 0; t < 4; ++t) {
          const int ours = child.quads[4 * f + i][t];
          const int theirs = osd_corners[(j + t) % 4];
          if (map[ours] < 0) {
            map[ours] = theirs;
            ++osd_used[theirs];
          }
          EXPECT_EQ(map[ours], theirs) << "level " << j + 1 << " vertex " << ours
                                       << ": the two topologies disagree";
        }
      }
    }
    for (int v = 0; v < child.num_vertices; ++v) EXPECT_GE(map[v], 0) << "unmapped vertex " << v;
    for (int u = 0; u < osd_child.GetNumVertices(); ++u)
      EXPECT_EQ(osd_used[u], 1) << "OpenSubdiv vertex " << u << " is not matched exactly once";
    face_map = std::move(child_faces);
    rotation = std::move(child_rotation);
  }
  return vertex_map;
}

double mesh_size(const Positions& p) {
  return (p.colwise().maxCoeff() - p.colwise().minCoeff()).norm();
}

double mean_edge_length(const Level& level, const Positions& p) {
  double sum = 0;
  for (const auto& [a, b] : level.edges) sum += (p.row(a) - p.row(b)).norm();
  return sum / level.num_edges();
}

struct Comparison {
  Hierarchy hierarchy;
  std::vector<std::vector<int>> vertex_map;
  std::vector<Positions> ours;
  std::vector<Positions> theirs;  // in OpenSubdiv's numbering
  // |ours - OpenSubdiv| per level-k vertex, ours numbering.
  Eigen::VectorXd difference(int k) const {
    Eigen::VectorXd d(ours[k].rows());
    for (int v = 0; v < d.size(); ++v) d[v] = (ours[k].row(v) - theirs[k].row(vertex_map[k][v])).norm();
    return d;
  }
};

Comparison compare_with_osd(const mesh::QuadMesh& m, int max_level) {
  Hierarchy hierarchy(m, max_level);
  const auto refiner = test::refined_osd_refiner(m, max_level, true);
  Comparison c{hierarchy, map_vertices_to_osd(hierarchy, *refiner), {},
               test::osd_level_positions(*refiner, m.vertices)};
  for (int k = 0; k <= max_level; ++k) c.ours.push_back(hierarchy.positions(m.vertices, k));
  return c;
}

using test::NamedMesh;

std::vector<NamedMesh> regular_meshes() {
  using namespace test;
  return {
      {"grid", jittered(grid(6, 4), 0.15, 1)},
      {"single_crease", jittered(single_crease(8, 6, 3), 0.15, 2)},
      {"t_junction", jittered(t_junction(8), 0.15, 3)},
      {"region_touching_boundary", jittered(region_touching_boundary(8), 0.15, 4)},
      {"crease_network", jittered(crease_network(), 0.15, 5)},
      {"figure4", jittered(figure4(), 0.05, 6)},
  };
}

TEST(OpenSubdiv, ComparedMeshesHaveOnlyValenceFourSmoothVertices) {
  for (const auto& [name, raw] : regular_meshes()) {
    const mesh::QuadMesh m = test::with_crease_junctions_tagged(raw);
    const Hierarchy hierarchy(m, 0);
    const Level& level0 = hierarchy.level(0);
    std::vector<int> valence(level0.num_vertices, 0);
    for (const auto& quad : level0.quads)
      for (int c : quad) ++valence[c];
    for (int v = 0; v < level0.num_vertices; ++v)
      if (level0.vertex_rules[v] == VertexRule::kSmooth) {
        EXPECT_EQ(valence[v], 4) << name << " vertex " << v;
      }
  }
}

TEST(OpenSubdiv, PositionsEqualCatmullClarkUpToLevelFiveOnValenceFourMeshes) {
  for (const auto& [name, raw] : regular_meshes()) {
    const mesh::QuadMesh m = test::with_crease_junctions_tagged(raw);
    const Comparison c = compare_with_osd(m, 5);
    const double tolerance = 1e-9 * mesh_size(m.vertices);
    for (int k = 0; k <= 5; ++k) EXPECT_LE(c.difference(k).maxCoeff(), tolerance) << name << " level " << k;
  }
}

TEST(OpenSubdiv, UntaggedCreaseEndsAndJunctionsDoDiffer) {
  // Without the junction tags the rules differ at crease ends and T-junctions (see top),
  // so the comparison above is sensitive to the vertex rules.
  const Comparison c = compare_with_osd(test::jittered(test::crease_network(), 0.15, 5), 2);
  mesh::QuadMesh untagged = test::jittered(test::crease_network(), 0.15, 5);
  untagged.crease_vertices.resize(4);  // only the grid's corners
  const Comparison u = compare_with_osd(untagged, 2);
  EXPECT_LE(c.difference(2).maxCoeff(), 1e-9 * 20);
  EXPECT_GT(u.difference(2).maxCoeff(), 1e-2);
}

TEST(OpenSubdiv, ValenceThreeAndFiveDifferOnlyByTheCentroidAveragingVertexRule) {
  for (int n : {3, 5}) {
    // The symmetric fan would keep its centre at the origin under either rule, so the
    // centre (vertex 0) is moved by a fifth of a level-0 edge length (edges are about 0.5).
    mesh::QuadMesh m = test::with_crease_junctions_tagged(test::extraordinary(n));
    m.vertices.row(0) << 0.08, 0.06;
    const Comparison c = compare_with_osd(m, 3);
    const Level& level0 = c.hierarchy.level(0);
    int centre = -1;
    std::vector<int> valence(level0.num_vertices, 0);
    for (const auto& quad : level0.quads)
      for (int v : quad) ++valence[v];
    for (int v = 0; v < level0.num_vertices; ++v)
      if (level0.vertex_rules[v] == VertexRule::kSmooth && valence[v] != 4) {
        EXPECT_EQ(centre, -1) << "more than one extraordinary vertex";
        centre = v;
      }
    ASSERT_GE(centre, 0);
    ASSERT_EQ(valence[centre], n);

    // Level 1: only the extraordinary vertex moves differently, by the two closed forms.
    const Eigen::VectorXd d1 = c.difference(1);
    for (int v = 0; v < d1.size(); ++v)
      if (v != centre) {
        EXPECT_LE(d1[v], 1e-12) << "valence " << n << " vertex " << v;
      }
    Eigen::RowVector2d neighbours = Eigen::RowVector2d::Zero(), centroids = Eigen::RowVector2d::Zero();
    for (int f = 0; f < level0.num_quads(); ++f) {
      const auto& q = level0.quads[f];
      const int at = static_cast<int>(std::find(q.begin(), q.end(), centre) - q.begin());
      if (at == 4) continue;
      neighbours += m.vertices.row(q[(at + 1) % 4]);
      centroids += 0.25 * (m.vertices.row(q[0]) + m.vertices.row(q[1]) + m.vertices.row(q[2]) +
                           m.vertices.row(q[3]));
    }
    const Eigen::RowVector2d v = m.vertices.row(centre);
    const Eigen::RowVector2d paper = v / 2 + (neighbours + centroids) / (4.0 * n);
    const Eigen::RowVector2d catmull_clark = (n - 2.0) / n * v + (neighbours + centroids) / double(n * n);
    EXPECT_LE((c.ours[1].row(centre) - paper).norm(), 1e-12);
    EXPECT_LE((c.theirs[1].row(c.vertex_map[1][centre]) - catmull_clark).norm(), 1e-12);

    // Level 3: the difference has spread over the neighbourhood; the issue quotes about 3%
    // of an edge length.
    const double relative = c.difference(3).maxCoeff() / mean_edge_length(level0, m.vertices);
    RecordProperty(fmt::format("valence{}_level3_difference_per_edge_length", n), std::to_string(relative));
    std::printf("valence %d: level-3 max |paper - Catmull-Clark| = %.4f level-0 edge lengths\n", n, relative);
    EXPECT_GT(relative, 0.005);
    EXPECT_LT(relative, 0.1);
  }
}

}  // namespace
}  // namespace geneatlas::subdiv
