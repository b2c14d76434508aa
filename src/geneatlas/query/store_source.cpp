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

// How errors name an image of a database.
std::string image_source(const store::Database& db, std::int64_t image) {
  return fmt::format("{} image {}", db.file().string(), image);
}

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
  return summarize(image_finest_counts(db, image), num_level0_quads);
}

}  // namespace

store::DerivedSummary query_summary(const store::CountGrid& fine, const std::string& source,
                                    const std::vector<int>& summary_levels) {
  check_summary_levels(summary_levels, source);
  const std::size_t per_level0 = std::size_t{1} << (2 * store::kFineLevel);
  if (fine.level != store::kFineLevel || fine.quads.empty() || fine.quads.size() % per_level0 != 0)
    throw Error(fmt::format("{}: query summaries need level-{} counts of whole level-0 quads", source, store::kFineLevel));
  const int num_level0_quads = static_cast<int>(fine.quads.size() / per_level0);
  return {band_sums_kind(summary_levels),
          encode_band_sums(summarize(to_quad_counts(fine.quads, source), num_level0_quads), summary_levels)};
}

std::vector<QuadCounts> image_finest_counts(const store::Database& db, std::int64_t image) {
  return to_quad_counts(db.image_counts(image, store::kFineLevel).quads,
                        image_source(db, image));
}

std::vector<store::ExpressionRef> query_genes(const store::Database& db, int section) {
  std::vector<store::ExpressionRef> genes = db.expressions(section);
  std::sort(genes.begin(), genes.end(), [](const auto& a, const auto& b) { return a.gene_name < b.gene_name; });
  return genes;
}

std::vector<store::DerivedSummary> ingest_summaries(const store::CountGrid& fine, const std::string& source) {
  return {query_summary(fine, source)};
}

int store_query_summaries(store::Database& db, const std::vector<int>& summary_levels) {
  check_summary_levels(summary_levels, db.file().string());
  const std::string kind = band_sums_kind(summary_levels);
  int stored = 0;
  for (const store::SectionInfo& section : db.sections())
    for (const store::ImageRecord& image : db.images({}, section.number)) {
      if (image.status == store::ImageStatus::failed || db.summary(image.id, kind)) continue;
      db.put_summary(image.id, kind,
                     query_summary(db.image_counts(image.id, store::kFineLevel),
                                   image_source(db, image.id), summary_levels)
                         .bytes);
      ++stored;
    }
  return stored;
}

DatabaseSource::DatabaseSource(std::shared_ptr<const store::Database> db, int section, std::vector<int> summary_levels)
    : db_(std::move(db)), section_(section), atlas_(db_->section_atlas(section)), summary_levels_(std::move(summary_levels)) {
  check_summary_levels(summary_levels_, db_->file().string());
  const int n0 = atlas_.mesh.num_quads();
  const std::string kind = band_sums_kind(summary_levels_);
  for (const store::ExpressionRef& ref : query_genes(*db_, section)) {
    const std::string source = image_source(*db_, ref.image_id);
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

void DatabaseSource::read_finest(int gene, std::int64_t first, std::int64_t last) const {
  const store::ByteReader read = [this](std::size_t offset, std::span<std::uint8_t> out) {
    if (offset + out.size() > blob_.size()) throw Error(fmt::format("{}: truncated counts", cached_source_));
    std::memcpy(out.data(), blob_.data() + offset, out.size());
  };
  if (cached_gene_ != gene) {
    cached_gene_ = -1;  // until the new gene's layout is read
    const std::int64_t image = genes_[gene].image_id;
    cached_source_ = image_source(*db_, image);
    blob_ = db_->counts_blob(image, store::kFineLevel);
    layout_ = store::read_layout(read, blob_.size(), cached_source_);
    const std::int64_t quads = num_level0_quads();
    if (layout_.num_quads != static_cast<std::size_t>(quads * kFinestPerLevel0))
      throw Error(fmt::format("{}: {} level-5 quads stored, the section has {}", cached_source_, layout_.num_quads,
                              quads * kFinestPerLevel0));
    decoded_.assign(quads, 0);
    counts_buffer_.resize(layout_.num_quads);
    codes_buffer_.resize(layout_.num_quads);
    nonzero_positions_.resize(quads);
    nonzero_codes_.resize(quads);
    supports_.resize(quads * kSupportWords);
    cached_gene_ = gene;
  }
  for (std::int64_t q = first; q < last;) {
    if (decoded_[q]) {
      ++q;
      continue;
    }
    std::int64_t end = q;
    while (end < last && !decoded_[end]) ++end;
    const std::size_t begin5 = q * kFinestPerLevel0, end5 = end * kFinestPerLevel0;
    const std::string source = fmt::format("{} (level-5 quads from {})", cached_source_, begin5);
    const std::vector<QuadCounts> counts = to_quad_counts(store::decode_range(read, layout_, begin5, end5, source), source);
    std::copy(counts.begin(), counts.end(), counts_buffer_.begin() + begin5);
    std::transform(counts.begin(), counts.end(), codes_buffer_.begin() + begin5, average_level_code);
    sparse_codes(std::span(codes_buffer_).subspan(begin5, end5 - begin5), run_);
    for (std::int64_t p = q; p < end; ++p) {
      const NonzeroCodes nonzero = run_.of(p - q);
      nonzero_positions_[p].assign(nonzero.positions.begin(), nonzero.positions.end());
      nonzero_codes_[p].assign(nonzero.codes.begin(), nonzero.codes.end());
      const auto support = run_.support_of(p - q);
      std::copy(support.begin(), support.end(), supports_.begin() + p * kSupportWords);
      decoded_[p] = 1;
    }
    q = end;
  }
}

void DatabaseSource::read_finest(int gene, QuadRange finest) const {
  if (finest.count == 0) return;
  read_finest(gene, finest.first / kFinestPerLevel0, (finest.first + finest.count - 1) / kFinestPerLevel0 + 1);
}

std::span<const std::uint8_t> DatabaseSource::finest_codes(int gene, QuadRange range) const {
  read_finest(gene, range);
  return std::span(codes_buffer_).subspan(range.first, range.count);
}

std::span<const QuadCounts> DatabaseSource::finest_counts(int gene, QuadRange range) const {
  read_finest(gene, range);
  return std::span(counts_buffer_).subspan(range.first, range.count);
}

NonzeroCodes DatabaseSource::nonzero_codes(int gene, std::int64_t level0_quad) const {
  read_finest(gene, level0_quad, level0_quad + 1);
  return {nonzero_positions_[level0_quad], nonzero_codes_[level0_quad]};
}

std::span<const std::uint64_t> DatabaseSource::nonzero_support(int gene, std::int64_t level0_quad) const {
  read_finest(gene, level0_quad, level0_quad + 1);
  return std::span(supports_).subspan(level0_quad * kSupportWords, kSupportWords);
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
