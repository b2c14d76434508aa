#include "synthetic_section.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <fmt/format.h>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/atlas/subdivided.h"
#include "geneatlas/core/error.h"

namespace geneatlas::query::bench {
namespace {

// splitmix64: fast, good enough for synthetic data, and the same on every platform.
struct Random {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  int below(int n) { return static_cast<int>(uniform() * n); }
};

// Per-cell level probabilities (high, medium, low) of expressing cells at intensity s in
// [0, 1].
std::array<double, 3> level_split(double s) {
  const double high = s * s, low = (1 - s) * (1 - s);
  return {high, 1 - high - low, low};
}

double segment_distance(double px, double py, double ax, double ay, double bx, double by) {
  const double dx = bx - ax, dy = by - ay, length2 = dx * dx + dy * dy;
  const double t = length2 > 0 ? std::clamp(((px - ax) * dx + (py - ay) * dy) / length2, 0.0, 1.0) : 0.0;
  return std::hypot(px - ax - t * dx, py - ay - t * dy);
}

}  // namespace

SyntheticSection synthetic_section() {
  SyntheticSection s;
  s.atlas = atlas::default_section(kSection);
  const atlas::Atlas fine = atlas::subdivided_atlas(s.atlas, kFinestLevel);
  const mesh::QuadMesh& m = fine.mesh;
  const auto n5 = static_cast<std::size_t>(m.num_quads());
  for (int id : s.atlas.mesh.quad_regions) s.region_index.push_back(s.atlas.region_index(id));
  const atlas::Region* cortex = s.atlas.find_region("isocortex");
  if (!cortex) throw Error(fmt::format("default section {} has no isocortex", kSection));
  // Boundary edges (in one quad only): the brain's outline, from which cortical depth is
  // measured.
  std::unordered_map<std::uint64_t, int> edge_uses;
  const auto edge_key = [](int a, int b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | static_cast<std::uint32_t>(std::max(a, b));
  };
  for (const auto& quad : m.quads)
    for (int k = 0; k < 4; ++k) ++edge_uses[edge_key(quad[k], quad[(k + 1) % 4])];
  std::vector<std::array<double, 4>> outline;
  for (const auto& [key, uses] : edge_uses)
    if (uses == 1) {
      const auto a = static_cast<int>(key >> 32), b = static_cast<int>(key & 0xffffffffu);
      outline.push_back({m.vertices(a, 0) / 1000, m.vertices(a, 1) / 1000, m.vertices(b, 0) / 1000, m.vertices(b, 1) / 1000});
    }
  s.x.resize(n5);
  s.y.resize(n5);
  s.cortex_depth.assign(n5, -1);
  s.cells_cdf.resize(n5);
  s.x_min = s.y_min = 1e9f;
  s.x_max = s.y_max = -1e9f;
  float thickness = 0;
  // Region densities relative to kCellsPerMm2, by region index.
  const double density[] = {0.8, 1.2, 1.0, 1.4, 1.0, 0.9, 1.6, 0.8, 1.3, 1.1, 0.9, 1.2, 1.0, 1.5};
  for (std::size_t q = 0; q < n5; ++q) {
    double cx = 0, cy = 0, area = 0;
    for (int k = 0; k < 4; ++k) {
      const int a = m.quads[q][k], b = m.quads[q][(k + 1) % 4];
      cx += m.vertices(a, 0) / 4000;
      cy += m.vertices(a, 1) / 4000;
      area += (m.vertices(a, 0) * m.vertices(b, 1) - m.vertices(b, 0) * m.vertices(a, 1)) / 2e6;  // mm^2
    }
    s.x[q] = static_cast<float>(cx);
    s.y[q] = static_cast<float>(cy);
    s.x_min = std::min(s.x_min, s.x[q]), s.x_max = std::max(s.x_max, s.x[q]);
    s.y_min = std::min(s.y_min, s.y[q]), s.y_max = std::max(s.y_max, s.y[q]);
    const int region = s.region_index[q >> (2 * kFinestLevel)];
    if (s.atlas.regions[region].id == cortex->id) {
      double depth = 1e9;
      for (const auto& e : outline) depth = std::min(depth, segment_distance(cx, cy, e[0], e[1], e[2], e[3]));
      s.cortex_depth[q] = static_cast<float>(depth);
      thickness = std::max(thickness, s.cortex_depth[q]);
    }
    const double lambda = std::abs(area) * kCellsPerMm2 * density[region % std::size(density)];
    double p = std::exp(-lambda), cumulative = 0;
    for (int k = 0; k < 8; ++k) {
      cumulative += p;
      s.cells_cdf[q][k] = static_cast<std::uint32_t>(std::min(cumulative, 1.0) * 4294967295.0);
      p *= lambda / (k + 1);
    }
  }
  for (float& d : s.cortex_depth)
    if (d >= 0) d /= thickness;
  return s;
}

std::string synthetic_gene_name(int gene) { return fmt::format("g{:05}", gene); }

Pattern synthetic_gene(const SyntheticSection& section, int gene, std::vector<QuadCounts>& finest) {
  Random rng{0x5eed0000ull + static_cast<std::uint64_t>(gene) * 7919};
  const double pick = rng.uniform();
  const Pattern pattern = pick < 0.20 ? Pattern::absent
                          : pick < 0.33 ? Pattern::ubiquitous
                          : pick < 0.58 ? Pattern::regional
                          : pick < 0.70 ? Pattern::graded
                          : pick < 0.83 ? Pattern::sparse
                          : pick < 0.93 ? Pattern::spot
                                        : Pattern::layer;
  const auto regions = static_cast<int>(section.atlas.regions.size());
  std::vector<double> region_fraction(regions);  // expressing fraction per region
  const double background = rng.uniform() * 0.03;
  std::fill(region_fraction.begin(), region_fraction.end(), background);
  const double intensity = 0.3 + 0.7 * rng.uniform();
  if (pattern == Pattern::ubiquitous) {
    const double f = 0.3 + 0.6 * rng.uniform();
    for (double& r : region_fraction) r = f * (0.7 + 0.3 * rng.uniform());
  } else if (pattern == Pattern::regional) {
    for (int k = 1 + rng.below(3); k > 0; --k) region_fraction[rng.below(regions)] = 0.5 + 0.45 * rng.uniform();
  } else if (pattern == Pattern::sparse) {
    for (int k = 1 + rng.below(4); k > 0; --k) region_fraction[rng.below(regions)] = 0.02 + 0.08 * rng.uniform();
  }
  const double width = section.x_max - section.x_min, height = section.y_max - section.y_min;
  const double angle = rng.uniform() * 6.283185307179586;
  const double spot_x = section.x_min + rng.uniform() * width, spot_y = section.y_min + rng.uniform() * height;
  const double spot_radius = 0.2 + 0.8 * rng.uniform();
  const double layer_depth = 0.15 + 0.7 * rng.uniform(), layer_width = 0.05 + 0.25 * rng.uniform();
  const double layer_fraction = 0.5 + 0.45 * rng.uniform();

  const std::size_t n5 = section.x.size();
  finest.assign(n5, QuadCounts{});
  std::array<std::uint32_t, 3> level_cdf{};  // high, +medium, +low among all cells
  for (std::size_t q = 0; q < n5; ++q) {
    if ((q & 15) == 0) {
      // The pattern is evaluated once per level-3 quad (~60 um), which is as smooth as
      // these patterns are.
      const double x = section.x[q], y = section.y[q];
      double fraction = region_fraction[section.region_index[q >> (2 * kFinestLevel)]], s = intensity;
      if (pattern == Pattern::graded) {
        const double t = std::clamp(((x - section.x_min - width / 2) * std::cos(angle) +
                                     (y - section.y_min - height / 2) * std::sin(angle)) / std::hypot(width, height) + 0.5,
                                    0.0, 1.0);
        fraction = 0.9 * t;
        s = 0.2 + 0.8 * t;
      } else if (pattern == Pattern::spot) {
        const double d2 = ((x - spot_x) * (x - spot_x) + (y - spot_y) * (y - spot_y)) / (spot_radius * spot_radius);
        fraction = std::max(background, 0.9 * std::exp(-d2));
      } else if (pattern == Pattern::layer && section.cortex_depth[q] >= 0) {
        const double d = (section.cortex_depth[q] - layer_depth) / layer_width;
        fraction = std::max(background, layer_fraction * std::exp(-d * d));
      }
      const auto split = level_split(s);
      level_cdf[0] = static_cast<std::uint32_t>(fraction * split[0] * 4294967295.0);
      level_cdf[1] = static_cast<std::uint32_t>(fraction * (split[0] + split[1]) * 4294967295.0);
      level_cdf[2] = static_cast<std::uint32_t>(fraction * 4294967295.0);
    }
    const std::uint64_t r = rng.next();
    const auto u = static_cast<std::uint32_t>(r);
    const auto& cdf = section.cells_cdf[q];
    int cells = 0;
    while (cells < 7 && u > cdf[cells]) ++cells;
    QuadCounts& c = finest[q];
    for (int k = 0; k < cells; ++k) {
      // The first cell's level from the upper half of r; more than one cell is rare.
      const auto v = static_cast<std::uint32_t>(k == 0 ? r >> 32 : rng.next());
      if (v < level_cdf[0]) ++c.high;
      else if (v < level_cdf[1]) ++c.medium;
      else if (v < level_cdf[2]) ++c.low;
      else ++c.none;
    }
  }
  return pattern;
}

}  // namespace geneatlas::query::bench
