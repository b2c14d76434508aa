#include "geneatlas/query/source.h"

#include <algorithm>

#include "geneatlas/core/error.h"

namespace geneatlas::query {

std::uint16_t QuadCounts::at(Level level) const {
  switch (level) {
    case Level::high: return high;
    case Level::medium: return medium;
    case Level::low: return low;
    case Level::none: return none;
  }
  GENEATLAS_ASSERT(false, "unknown expression level");
}

std::uint8_t average_level_code(const QuadCounts& c) {
  const std::uint64_t cells = c.total();
  if (cells == 0) return 0;
  const std::uint64_t weighted = 3ull * c.high + 2ull * c.medium + c.low;
  // round(85 * weighted / cells) with halves up, in integers so every implementation agrees.
  return static_cast<std::uint8_t>((2 * kCodesPerLevel * weighted + cells) / (2 * cells));
}

std::array<std::uint32_t, kBands> code_bands(std::uint8_t code) {
  std::array<std::uint32_t, kBands> bands{};
  for (int i = 0; i < kBands; ++i)
    bands[i] = static_cast<std::uint32_t>(std::clamp(code - kCodesPerLevel * i, 0, kCodesPerLevel));
  return bands;
}

int ExpressionSource::find_gene(const std::string& name) const {
  int lo = 0, hi = num_genes();
  while (lo < hi) {
    const int mid = lo + (hi - lo) / 2;
    if (gene_name(mid) < name) lo = mid + 1; else hi = mid;
  }
  return lo < num_genes() && gene_name(lo) == name ? lo : -1;
}

GeneSummaries summarize(std::span<const QuadCounts> finest, int num_level0_quads) {
  GENEATLAS_ASSERT(static_cast<std::int64_t>(finest.size()) ==
                       quads_at_level(num_level0_quads, kFinestLevel),
                   "level-5 data has the wrong size");
  GeneSummaries s;
  s.codes.resize(finest.size());
  for (std::size_t q = 0; q < finest.size(); ++q) s.codes[q] = average_level_code(finest[q]);
  // Level 4 from level 5, then each level from the next finer one (quad-tree order).
  for (int level = kFinestLevel - 1; level >= 0; --level) {
    const auto n = static_cast<std::size_t>(quads_at_level(num_level0_quads, level));
    s.bands[level].assign(n, {});
    s.counts[level].assign(n, {});
    for (std::size_t q = 0; q < 4 * n; ++q) {
      BandSums& b = s.bands[level][q / 4];
      CountSums& c = s.counts[level][q / 4];
      if (level == kFinestLevel - 1) {
        const auto bands = code_bands(s.codes[q]);
        for (int i = 0; i < kBands; ++i) b.band[i] += bands[i];
        const QuadCounts& f = finest[q];
        c.count[0] += f.high; c.count[1] += f.medium; c.count[2] += f.low; c.count[3] += f.none;
      } else {
        for (int i = 0; i < kBands; ++i) b.band[i] += s.bands[level + 1][q].band[i];
        for (int i = 0; i < 4; ++i) c.count[i] += s.counts[level + 1][q].count[i];
      }
    }
  }
  return s;
}

}  // namespace geneatlas::query
