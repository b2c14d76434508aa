#include "synthetic_section.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <fmt/format.h>

namespace geneatlas::query::bench {
namespace {

// Region ids on the 20 x 20 grid (column i posterior, row j dorsal).
enum RegionId { kOther = 0, kIsocortex, kThalamus, kHippocampus, kStriatum, kHypothalamus,
                kCerebellum, kBrainstem, kOlfactory, kNumRegions };

int region_at(int i, int j) {
  if (j >= 16 && j <= 18) return kIsocortex;
  if (j >= 8 && j <= 10 && i >= 9 && i <= 12) return kThalamus;
  if (j == 11 && i == 10) return kThalamus;
  if (j >= 12 && j <= 15 && i >= 9 && i <= 13) return kHippocampus;
  if (j >= 8 && j <= 14 && i >= 3 && i <= 7) return kStriatum;
  if (j >= 4 && j <= 7 && i >= 8 && i <= 12) return kHypothalamus;
  if (j >= 3 && j <= 15 && i >= 16) return kCerebellum;
  if (j <= 7 && i >= 13) return kBrainstem;
  if (i <= 1 && j >= 6 && j <= 14) return kOlfactory;
  return kOther;
}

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
// [0, 1]; the rest of the expressing fraction's complement is "none".
std::array<double, 3> level_split(double s) {
  const double high = s * s, low = (1 - s) * (1 - s);
  const double medium = 1 - high - low;
  return {high, medium, low};
}

}  // namespace

atlas::Atlas synthetic_atlas() {
  atlas::Atlas a;
  a.section = 6;
  a.name = "synthetic 20 x 20 sagittal section";
  const char* names[kNumRegions][2] = {{"other", "OT"},        {"isocortex", "CTX"},
                                       {"thalamus", "TH"},     {"hippocampus", "HIP"},
                                       {"striatum", "STR"},    {"hypothalamus", "HY"},
                                       {"cerebellum", "CB"},   {"brainstem", "BS"},
                                       {"olfactory bulb", "OB"}};
  for (int r = 0; r < kNumRegions; ++r) a.regions.push_back({r, names[r][0], names[r][1], "#808080", {}, {}});
  mesh::QuadMesh& m = a.mesh;
  m.vertices.resize((kColumns + 1) * (kRows + 1), 2);
  const auto vertex = [](int i, int j) { return j * (kColumns + 1) + i; };
  for (int j = 0; j <= kRows; ++j)
    for (int i = 0; i <= kColumns; ++i)
      m.vertices.row(vertex(i, j)) << i * kWidthMm * 1000 / kColumns, j * kHeightMm * 1000 / kRows;
  for (int j = 0; j < kRows; ++j)
    for (int i = 0; i < kColumns; ++i) {
      m.quads.push_back({vertex(i, j), vertex(i + 1, j), vertex(i + 1, j + 1), vertex(i, j + 1)});
      m.quad_regions.push_back(region_at(i, j));
    }
  return a;
}

QuadCentres quad_centres() {
  const std::int64_t n5 = quads_at_level(kColumns * kRows, kFinestLevel);
  QuadCentres c;
  c.x.resize(n5);
  c.y.resize(n5);
  // Child k of a quad lies at its corner k: (0,0), (1,0), (1,1), (0,1) counter-clockwise.
  const int dx[4] = {0, 1, 1, 0}, dy[4] = {0, 0, 1, 1};
  for (std::int64_t q = 0; q < n5; ++q) {
    const auto q0 = static_cast<int>(q >> 10);
    double u = 0, v = 0, size = 0.5;
    for (int level = 1; level <= kFinestLevel; ++level, size /= 2) {
      const int child = static_cast<int>((q >> (2 * (kFinestLevel - level))) & 3);
      u += dx[child] * size;
      v += dy[child] * size;
    }
    c.x[q] = static_cast<float>((q0 % kColumns + u + size) * kWidthMm / kColumns);
    c.y[q] = static_cast<float>((q0 / kColumns + v + size) * kHeightMm / kRows);
  }
  return c;
}

std::string synthetic_gene_name(int gene) { return fmt::format("g{:05}", gene); }

Pattern synthetic_gene(const atlas::Atlas& atlas, const QuadCentres& centres, int gene,
                       std::vector<QuadCounts>& finest) {
  Random rng{0x5eed0000ull + static_cast<std::uint64_t>(gene) * 7919};
  const double pick = rng.uniform();
  const Pattern pattern = pick < 0.20 ? Pattern::absent
                          : pick < 0.33 ? Pattern::ubiquitous
                          : pick < 0.58 ? Pattern::regional
                          : pick < 0.70 ? Pattern::graded
                          : pick < 0.83 ? Pattern::sparse
                          : pick < 0.93 ? Pattern::spot
                                        : Pattern::layer;
  // Pattern parameters.
  std::array<double, kNumRegions> region_fraction{};  // expressing fraction per region
  const double background = rng.uniform() * 0.03;
  region_fraction.fill(background);
  const double intensity = 0.3 + 0.7 * rng.uniform();
  if (pattern == Pattern::ubiquitous) {
    const double f = 0.3 + 0.6 * rng.uniform();
    for (double& r : region_fraction) r = f * (0.7 + 0.3 * rng.uniform());
  } else if (pattern == Pattern::regional) {
    for (int k = 1 + rng.below(3); k > 0; --k) region_fraction[1 + rng.below(kNumRegions - 1)] = 0.5 + 0.45 * rng.uniform();
  } else if (pattern == Pattern::sparse) {
    for (int k = 1 + rng.below(4); k > 0; --k) region_fraction[1 + rng.below(kNumRegions - 1)] = 0.02 + 0.08 * rng.uniform();
  }
  const double angle = rng.uniform() * 6.283185307179586;
  const double spot_x = rng.uniform() * kWidthMm, spot_y = rng.uniform() * kHeightMm;
  const double spot_radius = 0.2 + 0.8 * rng.uniform();
  const double layer_depth = 0.15 + 0.7 * rng.uniform(), layer_width = 0.05 + 0.25 * rng.uniform();
  const double cortex_bottom = 16.0 * kHeightMm / kRows, cortex_top = 19.0 * kHeightMm / kRows;
  const double layer_fraction = 0.5 + 0.45 * rng.uniform();

  const std::int64_t n5 = quads_at_level(atlas.mesh.num_quads(), kFinestLevel);
  const double cells_per_quad = kCellsPerMm2 * kWidthMm * kHeightMm / static_cast<double>(n5);
  // Regions differ in cell density.
  const double density[kNumRegions] = {0.8, 1.2, 1.0, 1.4, 1.0, 0.9, 1.6, 0.8, 1.3};
  // Poisson cumulative probabilities of 0..7 cells, per region, in 32-bit fixed point.
  std::array<std::array<std::uint32_t, 8>, kNumRegions> poisson{};
  for (int r = 0; r < kNumRegions; ++r) {
    const double lambda = cells_per_quad * density[r];
    double p = std::exp(-lambda), cumulative = 0;
    for (int k = 0; k < 8; ++k) {
      cumulative += p;
      poisson[r][k] = static_cast<std::uint32_t>(std::min(cumulative, 1.0) * 4294967295.0);
      p *= lambda / (k + 1);
    }
  }
  finest.assign(static_cast<std::size_t>(n5), QuadCounts{});
  std::array<std::uint32_t, 3> level_cdf{};  // high, +medium, +low among all cells
  for (std::int64_t q = 0; q < n5; ++q) {
    const int region = atlas.mesh.quad_regions[q >> 10];
    if ((q & 15) == 0) {
      // The pattern is evaluated once per level-3 quad (~60 um), which is as smooth as
      // these patterns are.
      const double x = centres.x[q], y = centres.y[q];
      double fraction = region_fraction[region], s = intensity;
      if (pattern == Pattern::graded) {
        const double t = std::clamp(((x - kWidthMm / 2) * std::cos(angle) + (y - kHeightMm / 2) * std::sin(angle)) / 6 + 0.5, 0.0, 1.0);
        fraction = 0.9 * t;
        s = 0.2 + 0.8 * t;
      } else if (pattern == Pattern::spot) {
        const double d2 = ((x - spot_x) * (x - spot_x) + (y - spot_y) * (y - spot_y)) / (spot_radius * spot_radius);
        fraction = std::max(background, 0.9 * std::exp(-d2));
      } else if (pattern == Pattern::layer && region == kIsocortex) {
        const double depth = (cortex_top - y) / (cortex_top - cortex_bottom);
        const double d = (depth - layer_depth) / layer_width;
        fraction = std::max(background, layer_fraction * std::exp(-d * d));
      }
      const auto split = level_split(s);
      level_cdf[0] = static_cast<std::uint32_t>(fraction * split[0] * 4294967295.0);
      level_cdf[1] = static_cast<std::uint32_t>(fraction * (split[0] + split[1]) * 4294967295.0);
      level_cdf[2] = static_cast<std::uint32_t>(fraction * 4294967295.0);
    }
    const std::uint64_t r = rng.next();
    const auto u = static_cast<std::uint32_t>(r);
    int cells = 0;
    while (cells < 7 && u > poisson[region][cells]) ++cells;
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
