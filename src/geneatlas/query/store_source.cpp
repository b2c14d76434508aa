#include "geneatlas/query/store_source.h"

#include <algorithm>
#include <limits>

#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/query/memory_source.h"

namespace geneatlas::query {

std::vector<QuadCounts> to_quad_counts(std::span<const store::CellCounts> counts, const std::string& source) {
  std::vector<QuadCounts> out(counts.size());
  constexpr std::uint32_t kMax = std::numeric_limits<std::uint16_t>::max();
  for (std::size_t q = 0; q < counts.size(); ++q) {
    const store::CellCounts& c = counts[q];
    if (std::max({c[0], c[1], c[2], c[3]}) > kMax)
      throw Error(fmt::format("{}: quad {} has more than {} cells of one level", source, q, kMax));
    out[q] = {static_cast<std::uint16_t>(c[0]), static_cast<std::uint16_t>(c[1]), static_cast<std::uint16_t>(c[2]),
              static_cast<std::uint16_t>(c[3])};
  }
  return out;
}

DatabaseSource::DatabaseSource(std::shared_ptr<const store::Database> db, int section, std::vector<int> summary_levels)
    : db_(std::move(db)), section_(section), atlas_(db_->section_atlas(section)), summary_levels_(std::move(summary_levels)) {
  check_summary_levels(summary_levels_, db_->file().string());
  const int n0 = atlas_.mesh.num_quads();
  for (const store::ExpressionRef& ref : db_->expressions(section)) {
    const std::string source = fmt::format("{} image {}", db_->file().string(), ref.image_id);
    const store::CountGrid fine = db_->image_counts(ref.image_id, store::kFineLevel);
    const GeneSummaries all = summarize(to_quad_counts(fine.quads, source), n0);
    Gene gene{ref.gene_name, ref.image_id, {}, {}};
    for (int level : summary_levels_) {
      gene.bands.push_back(all.bands[level]);
      gene.counts.push_back(all.counts[level]);
    }
    genes_.push_back(std::move(gene));
  }
  // The engine's gene ids follow byte-wise name order (the store sorts case-insensitively).
  std::sort(genes_.begin(), genes_.end(), [](const Gene& a, const Gene& b) { return a.name < b.name; });
}

int DatabaseSource::level_index(int level) const {
  const auto it = std::find(summary_levels_.begin(), summary_levels_.end(), level);
  GENEATLAS_ASSERT(it != summary_levels_.end(), "summary level not held");
  return static_cast<int>(it - summary_levels_.begin());
}

std::span<const BandSums> DatabaseSource::band_sums(int gene, int level, QuadRange range) const {
  return std::span(genes_[gene].bands[level_index(level)]).subspan(range.first, range.count);
}

std::span<const CountSums> DatabaseSource::count_sums(int gene, int level, QuadRange range) const {
  return std::span(genes_[gene].counts[level_index(level)]).subspan(range.first, range.count);
}

void DatabaseSource::read_finest(int gene) const {
  if (cached_gene_ == gene) return;
  const std::int64_t image = genes_[gene].image_id;
  const store::CountGrid fine = db_->image_counts(image, store::kFineLevel);
  counts_buffer_ = to_quad_counts(fine.quads, fmt::format("{} image {}", db_->file().string(), image));
  codes_buffer_.resize(counts_buffer_.size());
  std::transform(counts_buffer_.begin(), counts_buffer_.end(), codes_buffer_.begin(), average_level_code);
  cached_gene_ = gene;
}

std::span<const std::uint8_t> DatabaseSource::finest_codes(int gene, QuadRange range) const {
  read_finest(gene);
  return std::span(codes_buffer_).subspan(range.first, range.count);
}

std::span<const QuadCounts> DatabaseSource::finest_counts(int gene, QuadRange range) const {
  read_finest(gene);
  return std::span(counts_buffer_).subspan(range.first, range.count);
}

DatabaseStore::DatabaseStore(const std::filesystem::path& file, std::vector<int> summary_levels)
    : db_(std::make_shared<const store::Database>(store::Database::open(file, store::OpenMode::read_only))),
      summary_levels_(std::move(summary_levels)) {}

std::vector<int> DatabaseStore::sections() const {
  std::vector<int> out;
  for (const auto& s : db_->sections()) out.push_back(s.number);
  return out;
}

const ExpressionSource& DatabaseStore::section(int section) const {
  std::lock_guard lock(mutex_);
  auto& slot = sections_[section];
  if (!slot) {
    db_->section(section);  // throws naming the known sections
    slot = std::make_unique<DatabaseSource>(db_, section, summary_levels_);
  }
  return *slot;
}

}  // namespace geneatlas::query
