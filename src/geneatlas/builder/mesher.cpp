#include "geneatlas/builder/mesher.h"

#include <algorithm>
#include <map>
#include <queue>
#include <set>

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_mesh_face_base_2.h>
#include <CGAL/Delaunay_mesh_size_criteria_2.h>
#include <CGAL/Delaunay_mesher_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::builder {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_2<Kernel>;
using FaceBase = CGAL::Delaunay_mesh_face_base_2<Kernel>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase, FaceBase>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<Kernel, Tds, CGAL::Exact_predicates_tag>;
using Criteria = CGAL::Delaunay_mesh_size_criteria_2<Cdt>;
using Point = Cdt::Point;

// Indices into a chain's (smoothed) points that make its control polygon.
struct Polygon {
  std::vector<Vec2> points;
  std::vector<double> arc;  // arc length at each point
  std::vector<int> picks;   // increasing indices; closed chains wrap from the last to the first
  bool closed = false;
};

double deviation(const Polygon& p, int a, int b) {  // b may exceed size for the closing segment
  const int n = static_cast<int>(p.points.size());
  const Vec2 pa = p.points[a % n], pb = p.points[b % n];
  double worst = 0;
  for (int k = a + 1; k < b; ++k) worst = std::max(worst, distance_to_polyline(p.points[k % n], {pa, pb}, false));
  return worst;
}

double arc_between(const Polygon& p, int a, int b) {
  const int n = static_cast<int>(p.points.size());
  const double total = p.arc.back() + (p.closed ? (p.points.front() - p.points.back()).norm() : 0.0);
  return (b < n ? p.arc[b] : total + p.arc[b - n]) - p.arc[a];
}

void refine_polygon(Polygon& p, const MeshOptions& options, int min_segments) {
  const int n = static_cast<int>(p.points.size());
  bool changed = true;
  while (changed) {
    changed = false;
    std::vector<int> next;
    const int segments = p.closed ? static_cast<int>(p.picks.size()) : static_cast<int>(p.picks.size()) - 1;
    for (int s = 0; s < segments; ++s) {
      const int a = p.picks[s];
      const int b = s + 1 < static_cast<int>(p.picks.size()) ? p.picks[s + 1] : p.picks[0] + n;
      next.push_back(a);
      const bool too_few = segments < min_segments;
      if (b - a >= 2 && (too_few || deviation(p, a, b) > options.tolerance_um ||
                         arc_between(p, a, b) > options.max_segment_um)) {
        next.push_back(((a + b) / 2) % n);
        changed = true;
      }
    }
    if (!p.closed) next.push_back(p.picks.back());
    std::sort(next.begin(), next.end());
    next.erase(std::unique(next.begin(), next.end()), next.end());
    p.picks = std::move(next);
  }
}

bool segments_cross(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const double d1 = cross(a, b, c), d2 = cross(a, b, d), d3 = cross(c, d, a), d4 = cross(c, d, b);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return true;
  auto on_segment = [](const Vec2& p, const Vec2& q, const Vec2& r, double turn) {  // r on pq?
    return std::abs(turn) < 1e-9 && r.x() >= std::min(p.x(), q.x()) - 1e-9 && r.x() <= std::max(p.x(), q.x()) + 1e-9 &&
           r.y() >= std::min(p.y(), q.y()) - 1e-9 && r.y() <= std::max(p.y(), q.y()) + 1e-9;
  };
  return on_segment(a, b, c, d1) || on_segment(a, b, d, d2) || on_segment(c, d, a, d3) || on_segment(c, d, b, d4);
}

// Splits control-polygon segments that cross or nearly overlap others until none do.
void separate_polygons(std::vector<Polygon>& polygons) {
  for (int round = 0; round < 30; ++round) {
    struct Segment { int polygon, index; Vec2 a, b; };
    std::vector<Segment> segments;
    for (int p = 0; p < static_cast<int>(polygons.size()); ++p) {
      const Polygon& poly = polygons[p];
      const int m = static_cast<int>(poly.picks.size());
      const int count = poly.closed ? m : m - 1;
      for (int s = 0; s < count; ++s)
        segments.push_back({p, s, poly.points[poly.picks[s]], poly.points[poly.picks[(s + 1) % m]]});
    }
    std::vector<std::vector<int>> split(polygons.size());
    for (std::size_t i = 0; i < segments.size(); ++i)
      for (std::size_t j = i + 1; j < segments.size(); ++j) {
        const Segment& s = segments[i];
        const Segment& t = segments[j];
        const bool share_a = (s.a - t.a).norm() < 1e-9 || (s.a - t.b).norm() < 1e-9;
        const bool share_b = (s.b - t.a).norm() < 1e-9 || (s.b - t.b).norm() < 1e-9;
        bool bad = false;
        if (share_a && share_b) {
          bad = true;
        } else if (share_a || share_b) {
          const Vec2 shared = share_a ? s.a : s.b;
          const Vec2 u = (share_a ? s.b : s.a) - shared;
          const Vec2 v = ((t.a - shared).norm() < 1e-9 ? t.b : t.a) - shared;
          bad = u.dot(v) > std::cos(4.0 * M_PI / 180.0) * u.norm() * v.norm();
        } else {
          bad = segments_cross(s.a, s.b, t.a, t.b);
        }
        if (bad) {
          split[s.polygon].push_back(s.index);
          split[t.polygon].push_back(t.index);
        }
      }
    bool changed = false;
    for (std::size_t p = 0; p < polygons.size(); ++p) {
      Polygon& poly = polygons[p];
      const int n = static_cast<int>(poly.points.size());
      const int m = static_cast<int>(poly.picks.size());
      std::vector<int> picks = poly.picks;
      for (int s : split[p]) {
        const int a = poly.picks[s];
        const int b = s + 1 < m ? poly.picks[s + 1] : poly.picks[0] + n;
        if (b - a >= 2) {
          picks.push_back(((a + b) / 2) % n);
          changed = true;
        }
      }
      std::sort(picks.begin(), picks.end());
      picks.erase(std::unique(picks.begin(), picks.end()), picks.end());
      poly.picks = std::move(picks);
    }
    if (!changed) return;
  }
}

int label_at(const cv::Mat& labels, double pixel_um, const Vec2& p) {
  const int c = static_cast<int>(std::floor(p.x() / pixel_um));
  const int r = static_cast<int>(std::floor(labels.rows - p.y() / pixel_um));
  if (r < 0 || c < 0 || r >= labels.rows || c >= labels.cols) return 0;
  return labels.at<int>(r, c);
}

Vec2 to_vec(const Point& p) { return {p.x(), p.y()}; }

}  // namespace

MeshResult build_quad_mesh(const BoundaryNetwork& network, const cv::Mat& labels, const MeshOptions& options) {
  // 1. Control polygons.
  std::vector<Polygon> polygons;
  for (const BoundaryChain& chain : network.chains) {
    Polygon p;
    p.points = smoothed_points(chain, options.smoothing_um);
    p.closed = chain.closed;
    p.arc.assign(p.points.size(), 0.0);
    for (std::size_t i = 1; i < p.points.size(); ++i) p.arc[i] = p.arc[i - 1] + (p.points[i] - p.points[i - 1]).norm();
    const int n = static_cast<int>(p.points.size());
    if (p.closed) {
      if (n < 4) continue;  // a loop around a single pixel corner cannot be meshed
      p.picks = {0, n / 3, 2 * n / 3};
    } else {
      p.picks = {0, n - 1};
    }
    refine_polygon(p, options, p.closed ? 4 : chain.first_node == chain.last_node ? 3 : 1);
    polygons.push_back(std::move(p));
  }
  separate_polygons(polygons);

  // 2. Constrained Delaunay triangulation, refined to a minimum angle of ~20.7 degrees.
  Cdt cdt;
  std::vector<Cdt::Vertex_handle> node_handles;
  for (const Vec2& node : network.nodes) node_handles.push_back(cdt.insert(Point(node.x(), node.y())));
  std::size_t chain_index = 0;
  for (const BoundaryChain& chain : network.chains) {
    if (chain.closed && chain.points.size() < 4) continue;
    const Polygon& p = polygons[chain_index++];
    std::vector<Cdt::Vertex_handle> handles;
    for (std::size_t k = 0; k < p.picks.size(); ++k) {
      const bool first = k == 0, last = k + 1 == p.picks.size();
      if (!p.closed && first) handles.push_back(node_handles[chain.first_node]);
      else if (!p.closed && last) handles.push_back(node_handles[chain.last_node]);
      else handles.push_back(cdt.insert(Point(p.points[p.picks[k]].x(), p.points[p.picks[k]].y())));
    }
    if (p.closed) handles.push_back(handles.front());
    for (std::size_t k = 0; k + 1 < handles.size(); ++k)
      if (handles[k] != handles[k + 1]) cdt.insert_constraint(handles[k], handles[k + 1]);
  }
  if (options.min_angle_deg > 0) {
    const double sine = std::sin(options.min_angle_deg * M_PI / 180.0);
    CGAL::refine_Delaunay_mesh_2(cdt, Criteria(sine * sine, 0.0));
  }

  // 3. Faces: components separated by constraints, labelled by area-weighted majority.
  std::map<Cdt::Face_handle, int> component;
  std::vector<std::map<int, double>> votes;
  std::vector<Cdt::Face_handle> seeds;
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) seeds.push_back(f);
  for (Cdt::Face_handle seed : seeds) {
    if (component.count(seed)) continue;
    const int id = static_cast<int>(votes.size());
    votes.emplace_back();
    std::queue<Cdt::Face_handle> queue;
    queue.push(seed);
    component[seed] = id;
    while (!queue.empty()) {
      Cdt::Face_handle f = queue.front();
      queue.pop();
      if (!cdt.is_infinite(f)) {
        const Vec2 a = to_vec(f->vertex(0)->point()), b = to_vec(f->vertex(1)->point()), c = to_vec(f->vertex(2)->point());
        const double area = 0.5 * cross(a, b, c);
        const Vec2 g = (a + b + c) / 3;
        for (const Vec2& sample : std::array<Vec2, 4>{g, Vec2((g + a) / 2), Vec2((g + b) / 2), Vec2((g + c) / 2)})
          votes[id][label_at(labels, network.pixel_um, sample)] += area / 4;
      } else {
        votes[id][0] += 1e300;  // the unbounded component is the outside
      }
      for (int i = 0; i < 3; ++i) {
        if (cdt.is_constrained({f, i})) continue;
        Cdt::Face_handle g = f->neighbor(i);
        if (component.emplace(g, id).second) queue.push(g);
      }
    }
  }
  std::vector<int> component_label(votes.size(), 0);
  for (std::size_t id = 0; id < votes.size(); ++id) {
    double best = -1;
    for (const auto& [label, weight] : votes[id])
      if (weight > best) {
        best = weight;
        component_label[id] = label;
      }
  }

  MeshResult result;
  // 4. Triangles of the domain, paired into convex quads where the pair is well shaped.
  struct Triangle { std::array<Cdt::Vertex_handle, 3> v; int label; };
  std::vector<Triangle> triangles;
  std::map<Cdt::Face_handle, int> triangle_of;
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    const int label = component_label[component.at(f)];
    if (label <= 0) continue;
    triangle_of[f] = static_cast<int>(triangles.size());
    triangles.push_back({{f->vertex(0), f->vertex(1), f->vertex(2)}, label});
  }
  result.triangles = static_cast<int>(triangles.size());
  // Elements: 3 or 4 corner handles, counter-clockwise.
  std::vector<std::vector<Cdt::Vertex_handle>> elements;
  std::vector<int> element_label;
  std::vector<std::uint8_t> paired(triangles.size(), 0);
  if (options.pair_triangles) {
    struct Candidate { double score; int t, u; std::vector<Cdt::Vertex_handle> corners; };
    std::vector<Candidate> candidates;
    for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
      auto it = triangle_of.find(f);
      if (it == triangle_of.end()) continue;
      for (int i = 0; i < 3; ++i) {
        if (cdt.is_constrained({f, i})) continue;
        auto jt = triangle_of.find(f->neighbor(i));
        if (jt == triangle_of.end() || jt->second <= it->second) continue;
        if (triangles[jt->second].label != triangles[it->second].label) continue;
        const Cdt::Face_handle g = f->neighbor(i);
        const Cdt::Vertex_handle opposite = g->vertex(g->index(f));
        // Quad: f's vertex i, then i+1, the neighbour's far vertex, i+2 (counter-clockwise).
        std::vector<Cdt::Vertex_handle> corners{f->vertex(i), f->vertex((i + 1) % 3), opposite, f->vertex((i + 2) % 3)};
        double worst = 0;
        bool convex = true;
        for (int k = 0; k < 4; ++k) {
          const Vec2 p = to_vec(corners[(k + 3) % 4]->point()), q = to_vec(corners[k]->point()), r = to_vec(corners[(k + 1) % 4]->point());
          const Vec2 u = p - q, w = r - q;
          if (cross(p, q, r) >= 0) convex = false;  // corner q must turn left: (q-p) x (r-q) > 0
          const double angle = std::acos(std::clamp(u.dot(w) / (u.norm() * w.norm()), -1.0, 1.0));
          worst = std::max(worst, std::abs(angle - M_PI / 2));
        }
        if (convex && worst < options.max_pair_deviation_deg * M_PI / 180.0)
          candidates.push_back({worst, it->second, jt->second, corners});
      }
    }
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) { return x.score < y.score; });
    for (const Candidate& c : candidates) {
      if (paired[c.t] || paired[c.u]) continue;
      paired[c.t] = paired[c.u] = 1;
      elements.push_back(c.corners);
      element_label.push_back(triangles[c.t].label);
    }
  }
  for (std::size_t t = 0; t < triangles.size(); ++t)
    if (!paired[t]) {
      elements.push_back({triangles[t].v.begin(), triangles[t].v.end()});
      element_label.push_back(triangles[t].label);
    }

  // 5. One split makes it all-quad: each element -> one quad per corner (corner, edge
  // midpoint, centroid, previous edge midpoint). Shared edges share their midpoints.
  mesh::QuadMesh& m = result.mesh;
  std::map<Cdt::Vertex_handle, int> vertex_id;
  std::map<std::pair<int, int>, int> midpoint_id;
  std::vector<Vec2> positions;
  auto vertex = [&](Cdt::Vertex_handle v) {
    auto [it, fresh] = vertex_id.emplace(v, static_cast<int>(positions.size()));
    if (fresh) positions.push_back(to_vec(v->point()));
    return it->second;
  };
  auto midpoint = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    auto [it, fresh] = midpoint_id.emplace(key, static_cast<int>(positions.size()));
    if (fresh) positions.push_back(0.5 * (positions[a] + positions[b]));
    return it->second;
  };
  // Crease edges: constrained CDT edges (the chains) and edges between different labels.
  std::set<std::pair<Cdt::Vertex_handle, Cdt::Vertex_handle>> crease_pairs;
  for (auto e = cdt.finite_edges_begin(); e != cdt.finite_edges_end(); ++e) {
    const Cdt::Face_handle f = e->first, g = f->neighbor(e->second);
    const auto fi = triangle_of.find(f), gi = triangle_of.find(g);
    const int lf = fi == triangle_of.end() ? 0 : triangles[fi->second].label;
    const int lg = gi == triangle_of.end() ? 0 : triangles[gi->second].label;
    if (lf == 0 && lg == 0) continue;
    if (cdt.is_constrained(*e) || lf != lg) {
      Cdt::Vertex_handle a = f->vertex((e->second + 1) % 3), b = f->vertex((e->second + 2) % 3);
      crease_pairs.insert(std::minmax(a, b));
    }
  }
  std::set<std::pair<int, int>> creases;
  for (std::size_t k = 0; k < elements.size(); ++k) {
    const auto& corners = elements[k];
    const int n = static_cast<int>(corners.size());
    std::vector<int> v(n), mid(n);
    Vec2 centre_point = Vec2::Zero();
    for (int i = 0; i < n; ++i) {
      v[i] = vertex(corners[i]);
      centre_point += positions[v[i]] / n;
    }
    for (int i = 0; i < n; ++i) {
      mid[i] = midpoint(v[i], v[(i + 1) % n]);
      if (crease_pairs.count(std::minmax(corners[i], corners[(i + 1) % n]))) {
        creases.insert(std::minmax(v[i], mid[i]));
        creases.insert(std::minmax(mid[i], v[(i + 1) % n]));
      }
    }
    const int centre = static_cast<int>(positions.size());
    positions.push_back(centre_point);
    for (int i = 0; i < n; ++i) {
      m.quads.push_back({v[i], mid[i], centre, mid[(i + n - 1) % n]});
      m.quad_regions.push_back(element_label[k]);
    }
  }
  if (m.quads.empty()) throw Error("the label image has no region to mesh");
  m.vertices.resize(static_cast<Eigen::Index>(positions.size()), 2);
  for (std::size_t i = 0; i < positions.size(); ++i) m.vertices.row(i) = positions[i].transpose();
  std::vector<int> crease_count(positions.size(), 0);
  for (const auto& [a, b] : creases) {
    m.crease_edges.push_back({a, b});
    ++crease_count[a];
    ++crease_count[b];
  }
  std::set<int> corners;
  for (std::size_t v = 0; v < positions.size(); ++v)
    if (crease_count[v] > 0 && crease_count[v] != 2) corners.insert(static_cast<int>(v));
  for (const auto& h : node_handles)
    if (auto it = vertex_id.find(h); it != vertex_id.end() && crease_count[it->second] > 0) corners.insert(it->second);
  m.crease_vertices.assign(corners.begin(), corners.end());
  return result;
}

}  // namespace geneatlas::builder
