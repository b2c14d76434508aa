#include "geneatlas/store/counts.h"

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::store {

const char* level_name(ExpressionLevel level) {
  switch (level) {
    case ExpressionLevel::high: return "high";
    case ExpressionLevel::medium: return "medium";
    case ExpressionLevel::low: return "low";
    case ExpressionLevel::none: return "none";
  }
  return "?";
}

CountGrid coarsen(const CountGrid& grid, int coarse_level) {
  if (coarse_level < 0 || coarse_level > grid.level)
    throw Error(fmt::format("count grid of level {}: cannot summarise at level {}", grid.level, coarse_level));
  const std::size_t block = std::size_t{1} << (2 * (grid.level - coarse_level));
  if (grid.quads.size() % block != 0)
    throw Error(fmt::format("count grid of level {} has {} quads, not a multiple of {}", grid.level,
                            grid.quads.size(), block));
  CountGrid out{coarse_level, std::vector<CellCounts>(grid.quads.size() / block, CellCounts{})};
  for (std::size_t q = 0; q < grid.quads.size(); ++q) {
    CellCounts& parent = out.quads[q / block];
    for (int l = 0; l < kNumLevels; ++l) parent[l] += grid.quads[q][l];
  }
  return out;
}

double average_level(const CellCounts& c) {
  const std::uint64_t n = total(c);
  if (n == 0) return 0.0;
  return (3.0 * c[0] + 2.0 * c[1] + 1.0 * c[2]) / static_cast<double>(n);
}

}  // namespace geneatlas::store
