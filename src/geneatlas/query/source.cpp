#include "geneatlas/query/source.h"

#include <algorithm>
#include <cctype>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::query {

Level parse_level(std::string_view name) {
  for (Level level : {Level::none, Level::low, Level::medium, Level::high}) {
    const std::string_view known = level_name(level);
    if (name.size() == known.size() &&
        std::equal(name.begin(), name.end(), known.begin(),
                   [](char a, char b) { return std::tolower(static_cast<unsigned char>(a)) == b; }))
      return level;
  }
  throw Error(fmt::format("unknown expression level \"{}\" (expected high, medium, low or none)", name));
}

const char* level_name(Level level) {
  switch (level) {
    case Level::high: return "high";
    case Level::medium: return "medium";
    case Level::low: return "low";
    case Level::none: return "none";
  }
  GENEATLAS_ASSERT(false, "unknown expression level");
}

std::uint16_t QuadCounts::at(Level level) const {
  switch (level) {
    case Level::high: return high;
    case Level::medium: return medium;
    case Level::low: return low;
    case Level::none: return none;
  }
  GENEATLAS_ASSERT(false, "unknown expression level");
}

namespace {

// round(85 * (3 h + 2 m + l) / N) with halves up, in integers so every implementation agrees.
std::uint8_t average_code(std::uint64_t high, std::uint64_t medium, std::uint64_t low, std::uint64_t none) {
  const std::uint64_t cells = high + medium + low + none;
  if (cells == 0) return 0;
  const std::uint64_t weighted = 3 * high + 2 * medium + low;
  return static_cast<std::uint8_t>((2 * kCodesPerLevel * weighted + cells) / (2 * cells));
}

}  // namespace

std::uint8_t average_level_code(const QuadCounts& c) { return average_code(c.high, c.medium, c.low, c.none); }

std::uint8_t summed_level_code(const CountSums& c) {
  return average_code(c.count[0], c.count[1], c.count[2], c.count[3]);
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

std::span<const BandSums> ExpressionSource::band_sums_of_all_genes(int, std::int64_t) const { return {}; }
std::span<const CountSums> ExpressionSource::count_sums_of_all_genes(int, std::int64_t) const { return {}; }
NonzeroCodes ExpressionSource::nonzero_codes(int, std::int64_t) const {
  GENEATLAS_ASSERT(false, "this source holds no sparse level-5 codes");
}

std::span<const std::uint64_t> ExpressionSource::nonzero_support(int, std::int64_t) const {
  GENEATLAS_ASSERT(false, "this source holds no sparse level-5 codes");
}

NonzeroCodes SparseCodes::of(std::int64_t level0_quad) const {
  const std::uint32_t first = offsets[level0_quad], count = offsets[level0_quad + 1] - first;
  return {std::span(positions).subspan(first, count), std::span(codes).subspan(first, count)};
}

void sparse_codes(std::span<const std::uint8_t> finest_codes, SparseCodes& out) {
  GENEATLAS_ASSERT(finest_codes.size() % kFinestPerLevel0 == 0, "level-5 codes of whole level-0 quads");
  out.offsets.assign(1, 0);
  out.positions.clear();
  out.codes.clear();
  out.support.assign(finest_codes.size() / 64, 0);
  for (std::size_t q = 0; q < finest_codes.size(); ++q) {
    if (finest_codes[q] != 0) {
      out.support[q / 64] |= std::uint64_t{1} << (q % 64);
      out.positions.push_back(static_cast<std::uint16_t>(q % kFinestPerLevel0));
      out.codes.push_back(finest_codes[q]);
    }
    if ((q + 1) % kFinestPerLevel0 == 0) out.offsets.push_back(static_cast<std::uint32_t>(out.codes.size()));
  }
}

void QuadMajorLevel0::build(const ExpressionSource& source, bool with_counts) {
  genes_ = static_cast<std::size_t>(source.num_genes());
  const auto n0 = static_cast<std::size_t>(source.num_level0_quads());
  bands_.resize(n0 * genes_);
  counts_.resize(with_counts ? n0 * genes_ : 0);
  const QuadRange all{0, static_cast<std::int64_t>(n0)};
  for (std::size_t g = 0; g < genes_; ++g) {
    const auto b = source.band_sums(static_cast<int>(g), 0, all);
    for (std::size_t q = 0; q < n0; ++q) bands_[q * genes_ + g] = b[q];
    if (!with_counts) continue;
    const auto c = source.count_sums(static_cast<int>(g), 0, all);
    for (std::size_t q = 0; q < n0; ++q) counts_[q * genes_ + g] = c[q];
  }
}

std::span<const BandSums> QuadMajorLevel0::bands(std::int64_t quad) const {
  return bands_.empty() ? std::span<const BandSums>{} : std::span(bands_).subspan(quad * genes_, genes_);
}

std::span<const CountSums> QuadMajorLevel0::counts(std::int64_t quad) const {
  return counts_.empty() ? std::span<const CountSums>{} : std::span(counts_).subspan(quad * genes_, genes_);
}

GeneSummaries summarize(std::span<const QuadCounts> finest, int num_level0_quads) {
  GeneSummaries s;
  summarize(finest, num_level0_quads, s);
  return s;
}

void summarize(std::span<const QuadCounts> finest, int num_level0_quads, GeneSummaries& s) {
  GENEATLAS_ASSERT(static_cast<std::int64_t>(finest.size()) ==
                       quads_at_level(num_level0_quads, kFinestLevel),
                   "level-5 data has the wrong size");
  // Codes of quads with few cells from a table (most quads have 0..3 cells).
  constexpr int kTableCells = 16;
  static const auto table = [] {
    std::array<std::array<std::uint8_t, 3 * kTableCells + 1>, kTableCells> t{};
    for (int n = 0; n < kTableCells; ++n)
      for (int w = 0; w <= 3 * n; ++w)
        t[n][w] = average_level_code({static_cast<std::uint16_t>(w / 3), static_cast<std::uint16_t>(w % 3 / 2),
                                      static_cast<std::uint16_t>(w % 3 % 2), static_cast<std::uint16_t>(n - w / 3 - w % 3 / 2 - w % 3 % 2)});
    return t;
  }();
  static const auto bands = [] {
    std::array<std::array<std::uint32_t, kBands>, 256> b{};
    for (int code = 0; code < 256; ++code) b[code] = code_bands(static_cast<std::uint8_t>(code));
    return b;
  }();
  s.codes.resize(finest.size());
  for (std::size_t q = 0; q < finest.size(); ++q) {
    const QuadCounts& c = finest[q];
    const std::uint32_t cells = c.total();
    s.codes[q] = cells < kTableCells ? table[cells][3u * c.high + 2u * c.medium + c.low]
                                     : average_level_code(c);
  }
  // Level 4 from level 5, then each level from the next finer one (quad-tree order).
  for (int level = kFinestLevel - 1; level >= 0; --level) {
    const auto n = static_cast<std::size_t>(quads_at_level(num_level0_quads, level));
    s.bands[level].resize(n);
    s.counts[level].resize(n);
    for (std::size_t parent = 0; parent < n; ++parent) {
      BandSums b{};
      CountSums c{};
      for (std::size_t q = 4 * parent; q < 4 * parent + 4; ++q) {
        if (level == kFinestLevel - 1) {
          for (int i = 0; i < kBands; ++i) b.band[i] += bands[s.codes[q]][i];
          const QuadCounts& f = finest[q];
          c.count[0] += f.high; c.count[1] += f.medium; c.count[2] += f.low; c.count[3] += f.none;
        } else {
          for (int i = 0; i < kBands; ++i) b.band[i] += s.bands[level + 1][q].band[i];
          for (int i = 0; i < 4; ++i) c.count[i] += s.counts[level + 1][q].count[i];
        }
      }
      s.bands[level][parent] = b;
      s.counts[level][parent] = c;
    }
  }
}

}  // namespace geneatlas::query
