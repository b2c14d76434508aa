#include "geneatlas/query/memory_source.h"

#include <algorithm>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::query {

void check_summary_levels(std::span<const int> levels, const std::string& source) {
  const bool ok = !levels.empty() && levels.front() == 0 && levels.back() < kFinestLevel &&
                  std::adjacent_find(levels.begin(), levels.end(),
                                     [](int a, int b) { return a >= b; }) == levels.end();
  if (!ok)
    throw Error(fmt::format("{}: summary levels must ascend from 0 and lie below level {}",
                            source, kFinestLevel));
}

InMemorySource::InMemorySource(atlas::Atlas atlas, std::vector<GeneCounts> genes,
                               std::vector<int> summary_levels)
    : atlas_(std::move(atlas)), summary_levels_(std::move(summary_levels)) {
  check_summary_levels(summary_levels_, "in-memory expression source");
  const int n0 = atlas_.mesh.num_quads();
  const auto n5 = static_cast<std::size_t>(quads_at_level(n0, kFinestLevel));
  std::sort(genes.begin(), genes.end(),
            [](const GeneCounts& a, const GeneCounts& b) { return a.name < b.name; });
  genes_.reserve(genes.size());
  for (GeneCounts& g : genes) {
    if (g.finest.size() != n5)
      throw Error(fmt::format("gene {}: {} level-5 quads of data, the atlas has {}", g.name,
                              g.finest.size(), n5));
    if (!genes_.empty() && genes_.back().name == g.name)
      throw Error(fmt::format("gene {} appears more than once", g.name));
    GeneSummaries s = summarize(g.finest, n0);
    for (int level = 0; level < kFinestLevel; ++level)
      if (!std::binary_search(summary_levels_.begin(), summary_levels_.end(), level)) {
        s.bands[level] = {};
        s.counts[level] = {};
      }
    SparseCodes nonzero;
    sparse_codes(s.codes, nonzero);
    genes_.push_back({std::move(g.name), std::move(g.finest), std::move(s), std::move(nonzero)});
  }
  build_quad_major_level0(true);
}

std::span<const BandSums> InMemorySource::band_sums(int gene, int level, QuadRange r) const {
  return std::span(genes_[gene].summaries.bands[level]).subspan(r.first, r.count);
}

std::span<const CountSums> InMemorySource::count_sums(int gene, int level, QuadRange r) const {
  return std::span(genes_[gene].summaries.counts[level]).subspan(r.first, r.count);
}

std::span<const std::uint8_t> InMemorySource::finest_codes(int gene, QuadRange r) const {
  return std::span(genes_[gene].summaries.codes).subspan(r.first, r.count);
}

std::span<const QuadCounts> InMemorySource::finest_counts(int gene, QuadRange r) const {
  return std::span(genes_[gene].finest).subspan(r.first, r.count);
}

void SectionStore::add(int section, std::unique_ptr<ExpressionSource> source) {
  if (!sections_.emplace(section, std::move(source)).second)
    throw Error(fmt::format("section {} added twice", section));
}

std::vector<int> SectionStore::sections() const {
  std::vector<int> out;
  for (const auto& [number, source] : sections_) out.push_back(number);
  return out;
}

const ExpressionSource& SectionStore::section(int section) const {
  const auto it = sections_.find(section);
  if (it == sections_.end()) throw Error(fmt::format("unknown section {}", section));
  return *it->second;
}

}  // namespace geneatlas::query
