#include "geneatlas/builder/fit.h"

#include <algorithm>
#include <set>
#include <unordered_map>

#include <Eigen/Dense>

#include "geneatlas/core/error.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::builder {
namespace {

Vec2 closest_on_polyline(const Vec2& p, const std::vector<Vec2>& line, bool closed) {
  Vec2 best = line.front();
  double best_d = std::numeric_limits<double>::infinity();
  const std::size_t n = line.size();
  const std::size_t segments = closed ? n : n - 1;
  for (std::size_t s = 0; s < segments; ++s) {
    const Vec2& a = line[s];
    const Vec2 ab = line[(s + 1) % n] - a;
    const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-300), 0.0, 1.0);
    const Vec2 q = a + t * ab;
    const double d = (q - p).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = q;
    }
  }
  return best;
}

double min_corner_turn(const mesh::QuadMesh& m, int q) {
  double worst = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 4; ++i)
    worst = std::min(worst, cross(m.vertex(m.quads[q][i]), m.vertex(m.quads[q][(i + 1) % 4]),
                                  m.vertex(m.quads[q][(i + 2) % 4])));
  return worst;
}

}  // namespace

void fit_crease_curves(mesh::QuadMesh& m0, const BoundaryNetwork& network, const FitOptions& options) {
  const subdiv::Hierarchy hierarchy(m0, options.level);
  const SparseMatrix s = hierarchy.subdivision_matrix(options.level);
  std::vector<std::vector<Vec2>> targets;
  for (const BoundaryChain& chain : network.chains) targets.push_back(smoothed_points(chain, options.smoothing_um));
  std::vector<std::uint8_t> is_corner(m0.num_vertices(), 0);
  for (int v : m0.crease_vertices) is_corner[v] = 1;

  for (const subdiv::CreaseCurve& curve : subdiv::extract_crease_curves(hierarchy)) {
    const std::vector<int> coarse = subdiv::curve_vertex_ids(hierarchy, curve, 0);
    const std::vector<int> fine = subdiv::curve_vertex_ids(hierarchy, curve, options.level);
    // The traced chain this curve stands for: the nearest one on average.
    int chain = -1;
    double chain_distance = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < targets.size(); ++c) {
      if (network.chains[c].closed != curve.closed) continue;
      double total = 0;
      for (int v : coarse) total += distance_to_polyline(m0.vertex(v), targets[c], network.chains[c].closed);
      if (total < chain_distance) {
        chain_distance = total;
        chain = static_cast<int>(c);
      }
    }
    if (chain < 0) continue;
    const bool closed = network.chains[chain].closed;
    std::unordered_map<int, int> local;
    for (int v : coarse) local.emplace(v, static_cast<int>(local.size()));
    const int n = static_cast<int>(local.size());
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(fine.size()), n);
    for (std::size_t i = 0; i < fine.size(); ++i)
      for (SparseMatrix::InnerIterator it(s, fine[i]); it; ++it) {
        auto found = local.find(static_cast<int>(it.col()));
        GENEATLAS_ASSERT(found != local.end(), "a crease point depends on a vertex off its curve");
        a(static_cast<Eigen::Index>(i), found->second) += it.value();
      }
    // Second differences of the control polygon, for a little smoothness.
    std::vector<std::array<int, 3>> triples;
    const int m = static_cast<int>(coarse.size());
    for (int i = 0; i < m; ++i) {
      if (!curve.closed && (i == 0 || i == m - 1)) continue;
      triples.push_back({local[coarse[(i + m - 1) % m]], local[coarse[i]], local[coarse[(i + 1) % m]]});
    }
    Eigen::MatrixXd p(n, 2);
    for (const auto& [v, i] : local) p.row(i) = m0.vertices.row(v);
    std::vector<int> free;
    for (const auto& [v, i] : local)
      if (!is_corner[v]) free.push_back(i);
    if (free.empty()) continue;
    std::sort(free.begin(), free.end());
    Eigen::MatrixXd d = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(triples.size()), n);
    for (std::size_t t = 0; t < triples.size(); ++t) {
      d(t, triples[t][0]) += 1;
      d(t, triples[t][1]) -= 2;
      d(t, triples[t][2]) += 1;
    }
    const double w = options.smoothness_weight * static_cast<double>(fine.size()) / std::max(1, m);
    for (int round = 0; round < options.iterations; ++round) {
      const Eigen::MatrixXd current = a * p;
      Eigen::MatrixXd target(current.rows(), 2);
      for (Eigen::Index i = 0; i < current.rows(); ++i)
        target.row(i) = closest_on_polyline(current.row(i).transpose(), targets[chain], closed).transpose();
      // Unknowns: the free columns; corners stay where they are.
      const int k = static_cast<int>(free.size());
      Eigen::MatrixXd af(a.rows(), k), df(d.rows(), k);
      for (int j = 0; j < k; ++j) {
        af.col(j) = a.col(free[j]);
        df.col(j) = d.col(free[j]);
      }
      Eigen::MatrixXd fixed_p = p;
      for (int j : free) fixed_p.row(j).setZero();
      const Eigen::MatrixXd rhs_fit = target - a * fixed_p;
      const Eigen::MatrixXd rhs_smooth = -d * fixed_p;
      Eigen::MatrixXd normal = af.transpose() * af + w * df.transpose() * df;
      normal.diagonal().array() += 1e-9 * std::max(1.0, normal.diagonal().maxCoeff());
      const Eigen::MatrixXd rhs = af.transpose() * rhs_fit + w * df.transpose() * rhs_smooth;
      const Eigen::MatrixXd solution = normal.ldlt().solve(rhs);
      for (int j = 0; j < k; ++j) p.row(free[j]) = solution.row(j);
    }
    for (const auto& [v, i] : local)
      if (!is_corner[v]) m0.vertices.row(v) = p.row(i);
  }
}

void smooth_interior(mesh::QuadMesh& m0, int rounds) {
  const int nv = m0.num_vertices();
  std::vector<std::set<int>> neighbours(nv);
  std::vector<std::vector<int>> incident(nv);
  for (int q = 0; q < m0.num_quads(); ++q)
    for (int i = 0; i < 4; ++i) {
      const int v = m0.quads[q][i];
      neighbours[v].insert(m0.quads[q][(i + 1) % 4]);
      neighbours[v].insert(m0.quads[q][(i + 3) % 4]);
      incident[v].push_back(q);
    }
  std::vector<std::uint8_t> on_crease(nv, 0);
  for (const auto& e : m0.crease_edges) on_crease[e[0]] = on_crease[e[1]] = 1;
  for (int round = 0; round < rounds; ++round)
    for (int v = 0; v < nv; ++v) {
      if (on_crease[v] || neighbours[v].empty()) continue;
      Vec2 mean = Vec2::Zero();
      for (int u : neighbours[v]) mean += m0.vertex(u);
      mean /= static_cast<double>(neighbours[v].size());
      double before = std::numeric_limits<double>::infinity();
      for (int q : incident[v]) before = std::min(before, min_corner_turn(m0, q));
      const Vec2 old = m0.vertex(v);
      m0.vertices.row(v) = mean.transpose();
      double after = std::numeric_limits<double>::infinity();
      for (int q : incident[v]) after = std::min(after, min_corner_turn(m0, q));
      if (after <= 0 && after < before) m0.vertices.row(v) = old.transpose();
    }
}

void even_out_corner_fans(mesh::QuadMesh& m0, const std::vector<int>& corners) {
  std::set<std::pair<int, int>> creases;
  for (const auto& e : m0.crease_edges) creases.insert(std::minmax(e[0], e[1]));
  std::vector<std::uint8_t> on_crease(m0.num_vertices(), 0);
  for (const auto& e : m0.crease_edges) on_crease[e[0]] = on_crease[e[1]] = 1;
  for (int c : corners) {
    // Quads around c as (next, opposite, previous) corners, counter-clockwise.
    struct Corner { int next, opposite, previous; };
    std::vector<Corner> fan;
    for (const auto& quad : m0.quads)
      for (int i = 0; i < 4; ++i)
        if (quad[i] == c) fan.push_back({quad[(i + 1) % 4], quad[(i + 2) % 4], quad[(i + 3) % 4]});
    for (std::size_t start = 0; start < fan.size(); ++start) {
      if (!creases.count(std::minmax(c, fan[start].next))) continue;
      std::vector<Corner> sector{fan[start]};
      while (!creases.count(std::minmax(c, sector.back().previous)) && sector.size() <= fan.size()) {
        auto it = std::find_if(fan.begin(), fan.end(), [&](const Corner& f) { return f.next == sector.back().previous; });
        if (it == fan.end()) break;
        sector.push_back(*it);
      }
      if (!creases.count(std::minmax(c, sector.back().previous)) || sector.size() > fan.size()) continue;
      const Vec2 centre = m0.vertex(c);
      auto angle_of = [&](int v) { const Vec2 d = m0.vertex(v) - centre; return std::atan2(d.y(), d.x()); };
      const double from = angle_of(sector.front().next);
      double span = angle_of(sector.back().previous) - from;
      while (span <= 0) span += 2 * M_PI;
      const int k = static_cast<int>(sector.size());
      auto place = [&](int v, double angle) {
        if (on_crease[v]) return;
        const double radius = (m0.vertex(v) - centre).norm();
        m0.vertices.row(v) = (centre + radius * Vec2(std::cos(angle), std::sin(angle))).transpose();
      };
      for (int i = 0; i < k; ++i) {
        place(sector[i].opposite, from + (i + 0.5) * span / k);
        if (i + 1 < k) place(sector[i].previous, from + (i + 1) * span / k);
      }
    }
  }
}

std::vector<int> bad_quads_below(const subdiv::Hierarchy& hierarchy, const Positions& level0, int max_level) {
  GENEATLAS_ASSERT(hierarchy.max_level() >= max_level, "hierarchy too shallow for the check");
  std::set<int> bad;
  Positions p = level0;
  for (int k = 0; k <= max_level; ++k) {
    if (k > 0) p = hierarchy.refine_once(p, k - 1);
    const subdiv::Level& level = hierarchy.level(k);
    for (int q = 0; q < level.num_quads(); ++q) {
      const auto& quad = level.quads[q];
      const double area = signed_quad_area(p.row(quad[0]).transpose(), p.row(quad[1]).transpose(),
                                           p.row(quad[2]).transpose(), p.row(quad[3]).transpose());
      const auto corner = [&](int i) -> Vec2 { return p.row(quad[i]).transpose(); };
      if (!(area > 0) || (k == 0 && !mesh::is_simple_quad({corner(0), corner(1), corner(2), corner(3)})))
        bad.insert(q >> (2 * k));
    }
  }
  mesh::QuadMesh placed;
  placed.vertices = level0;
  placed.quads = hierarchy.level(0).quads;
  for (const auto& [a, b] : mesh::overlapping_quads(placed)) bad.insert({a, b});
  return {bad.begin(), bad.end()};
}

}  // namespace geneatlas::builder
