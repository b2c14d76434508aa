#include "query/fixtures.h"

#include <cmath>
#include <set>

#include <fmt/format.h>

#include "support/shapes.h"

namespace geneatlas::query::test {

atlas::Atlas strip_atlas(const std::vector<int>& region_of) {
  mesh::QuadMesh mesh = geneatlas::test::grid(static_cast<int>(region_of.size()), 1);
  mesh.quad_regions = region_of;
  atlas::Atlas a = geneatlas::test::as_atlas(std::move(mesh), "strip");
  a.section = 3;
  for (atlas::Region& r : a.regions)
    r.covers.push_back({100 + r.id % 2, fmt::format("S{}", r.id % 2), fmt::format("structure {}", r.id % 2)});
  return a;
}

namespace {

QuadCounts random_cells(std::mt19937& rng, double mean, const std::array<double, 4>& weights) {
  std::poisson_distribution<int> cells(mean);
  std::discrete_distribution<int> level(weights.begin(), weights.end());
  QuadCounts c;
  for (int n = cells(rng); n > 0; --n) {
    switch (level(rng)) {
      case 0: ++c.high; break;
      case 1: ++c.medium; break;
      case 2: ++c.low; break;
      default: ++c.none; break;
    }
  }
  return c;
}

std::array<double, 4> random_weights(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  std::array<double, 4> w{};
  for (double& x : w) x = u(rng) < 0.4 ? 0.0 : u(rng);
  if (w[0] + w[1] + w[2] + w[3] == 0) w[std::uniform_int_distribution<int>(0, 3)(rng)] = 1;
  return w;
}

}  // namespace

std::vector<GeneCounts> adversarial_genes(int n0, int count, std::mt19937& rng) {
  const std::size_t n5 = static_cast<std::size_t>(n0) << 10;
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<GeneCounts> genes;
  for (int g = 0; g < count; ++g) {
    GeneCounts gene{fmt::format("g{:03}", g), std::vector<QuadCounts>(n5)};
    const int style = std::uniform_int_distribution<int>(0, 5)(rng);
    if (style == 0 && !genes.empty()) {
      // An exact copy (ties), sometimes with one quad changed.
      gene.finest = genes[std::uniform_int_distribution<std::size_t>(0, genes.size() - 1)(rng)].finest;
      if (u(rng) < 0.5) gene.finest[std::uniform_int_distribution<std::size_t>(0, n5 - 1)(rng)] = {1, 0, 0, 0};
    } else if (style == 1) {
      // Blocks: constant statistics on quads of a random level.
      const int shift = 2 * std::uniform_int_distribution<int>(0, 5)(rng);
      std::array<double, 4> w = random_weights(rng);
      double mean = 1;
      for (std::size_t q = 0; q < n5; ++q) {
        if ((q & ((std::size_t{1} << shift) - 1)) == 0) {
          w = random_weights(rng);
          mean = u(rng) < 0.3 ? 0.0 : 3 * u(rng);
        }
        gene.finest[q] = random_cells(rng, mean, w);
      }
    } else if (style == 2) {
      // All cells of a level-j quad in one level-5 quad: the parents agree, the children do not.
      const int shift = 2 * std::uniform_int_distribution<int>(1, 5)(rng);
      for (std::size_t block = 0; block < (n5 >> shift); ++block) {
        const std::size_t q = (block << shift) + std::uniform_int_distribution<std::size_t>(0, (std::size_t{1} << shift) - 1)(rng);
        gene.finest[q] = random_cells(rng, 6, random_weights(rng));
      }
    } else if (style == 3) {
      // Mostly empty, a few quads with many cells.
      for (std::size_t q = 0; q < n5; ++q)
        if (u(rng) < 0.02) gene.finest[q] = random_cells(rng, 150, random_weights(rng));
    } else if (style == 4) {
      // Sparse single cells, as at about 0.6 cells per level-5 quad.
      const std::array<double, 4> w = random_weights(rng);
      for (QuadCounts& c : gene.finest) c = random_cells(rng, 0.6, w);
    } else {
      // Graded along the quad index, with a gene-specific level split.
      const std::array<double, 4> w = random_weights(rng);
      for (std::size_t q = 0; q < n5; ++q) {
        const double t = static_cast<double>(q) / static_cast<double>(n5);
        gene.finest[q] = random_cells(rng, 2, {w[0] * t, w[1], w[2], w[3] * (1 - t)});
      }
    }
    genes.push_back(std::move(gene));
  }
  return genes;
}

double reference_l1(const std::vector<QuadCounts>& gene, const std::vector<std::int64_t>& quads,
                    const std::vector<int>& target_codes) {
  double sum = 0;
  for (std::size_t i = 0; i < quads.size(); ++i) {
    const QuadCounts& c = gene[quads[i]];
    const double cells = c.high + c.medium + c.low + c.none;
    // One correctly rounded division, so that exact halves stay exact.
    const double code = cells == 0 ? 0 : std::floor(85.0 * (3.0 * c.high + 2.0 * c.medium + c.low) / cells + 0.5);
    sum += std::abs(code - target_codes[i]);
  }
  return sum / 85;
}

double reference_chi2(const std::vector<QuadCounts>& gene, const std::vector<std::int64_t>& quads,
                      const std::vector<std::array<double, 4>>& target) {
  double sum = 0;
  for (std::size_t i = 0; i < quads.size(); ++i) {
    const QuadCounts& c = gene[quads[i]];
    const std::array<double, 4> x{double(c.high), double(c.medium), double(c.low), double(c.none)};
    for (int k = 0; k < 4; ++k)
      if (x[k] + target[i][k] > 0) sum += std::pow(x[k] - target[i][k], 2) / (x[k] + target[i][k]);
  }
  return sum;
}

}  // namespace geneatlas::query::test
