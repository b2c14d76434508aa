#include "geneatlas/query/store_source.h"

#include <algorithm>
#include <cstring>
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

namespace {

// The database summary kind of band sums at a set of levels: u32 (little-endian, the
// layout of BandSums) per quad and band, level after level ascending.
std::string band_sums_kind(std::span<const int> levels) {
  std::string kind = "query.band_sums.v1.levels";
  for (int level : levels) kind += std::to_string(level);
  return kind;
}

std::size_t band_sums_bytes(int num_level0_quads, std::span<const int> levels) {
  std::size_t bytes = 0;
  for (int level : levels) bytes += quads_at_level(num_level0_quads, level) * sizeof(BandSums);
  return bytes;
}

std::vector<std::uint8_t> encode_band_sums(const GeneSummaries& s, std::span<const int> levels) {
  std::vector<std::uint8_t> bytes;
  for (int level : levels) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(s.bands[level].data());
    bytes.insert(bytes.end(), p, p + s.bands[level].size() * sizeof(BandSums));
  }
  return bytes;
}

GeneSummaries summarize_image(const store::Database& db, std::int64_t image, int num_level0_quads) {
  const store::CountGrid fine = db.image_counts(image, store::kFineLevel);
  return summarize(to_quad_counts(fine.quads, fmt::format("{} image {}", db.file().string(), image)), num_level0_quads);
}

}  // namespace

int store_query_summaries(store::Database& db, const std::vector<int>& summary_levels) {
  check_summary_levels(summary_levels, db.file().string());
  const std::string kind = band_sums_kind(summary_levels);
  int stored = 0;
  for (const store::SectionInfo& section : db.sections())
    for (const store::ImageRecord& image : db.images({}, section.number)) {
      if (image.status == store::ImageStatus::failed || db.summary(image.id, kind)) continue;
      db.put_summary(image.id, kind, encode_band_sums(summarize_image(db, image.id, section.num_level0_quads), summary_levels));
      ++stored;
    }
  return stored;
}

DatabaseSource::DatabaseSource(std::shared_ptr<const store::Database> db, int section, std::vector<int> summary_levels)
    : db_(std::move(db)), section_(section), atlas_(db_->section_atlas(section)), summary_levels_(std::move(summary_levels)) {
  check_summary_levels(summary_levels_, db_->file().string());
  const int n0 = atlas_.mesh.num_quads();
  const std::string kind = band_sums_kind(summary_levels_);
  for (const store::ExpressionRef& ref : db_->expressions(section)) {
    const std::string source = fmt::format("{} image {}", db_->file().string(), ref.image_id);
    Gene gene{ref.gene_name, ref.image_id, {}, {}};
    const auto stored = db_->summary(ref.image_id, kind);
    if (stored && stored->size() == band_sums_bytes(n0, summary_levels_)) {
      std::size_t at = 0;
      for (int level : summary_levels_) {
        std::vector<BandSums>& bands = gene.bands.emplace_back(quads_at_level(n0, level));
        std::memcpy(bands.data(), stored->data() + at, bands.size() * sizeof(BandSums));
        at += bands.size() * sizeof(BandSums);
      }
    } else {
      const GeneSummaries all = summarize_image(*db_, ref.image_id, n0);
      for (int level : summary_levels_) gene.bands.push_back(all.bands[level]);
      ++summarized_at_open_;
    }
    // Count sums are the store's own coarse counts.
    for (int level : summary_levels_) {
      const std::vector<QuadCounts> coarse = to_quad_counts(db_->image_counts(ref.image_id, level).quads, source);
      std::vector<CountSums>& counts = gene.counts.emplace_back(coarse.size());
      for (std::size_t q = 0; q < coarse.size(); ++q)
        counts[q].count = {coarse[q].high, coarse[q].medium, coarse[q].low, coarse[q].none};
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
  counts_buffer_ = to_quad_counts(db_->image_counts(image, store::kFineLevel).quads,
                                  fmt::format("{} image {}", db_->file().string(), image));
  codes_buffer_.resize(counts_buffer_.size());
  std::transform(counts_buffer_.begin(), counts_buffer_.end(), codes_buffer_.begin(), average_level_code);
  sparse_codes(codes_buffer_, nonzero_buffer_);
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

NonzeroCodes DatabaseSource::nonzero_codes(int gene, std::int64_t level0_quad) const {
  read_finest(gene);
  return nonzero_buffer_.of(level0_quad);
}

std::span<const std::uint64_t> DatabaseSource::nonzero_support(int gene, std::int64_t level0_quad) const {
  read_finest(gene);
  return nonzero_buffer_.support_of(level0_quad);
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
