#pragma once
// The query engine's ExpressionSource over the expression database (store::Database):
// per gene the image the store chooses for the section (best-fitting unflagged,
// store/database.h). Only coarse summaries are held in memory: count sums from the
// store's coarse counts, band sums from the summary the database keeps for the query
// (store_query_summaries; computed from level 5 at open where it is missing). Level-5 data
// is read from the database for the candidate genes only, one gene at a time (the engine
// asks for many quads of one candidate in a row), and of that gene only the level-0 quads
// asked for are decoded (one stored chunk each, encoding.h): a query reads its region.
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "geneatlas/query/source.h"
#include "geneatlas/store/database.h"
#include "geneatlas/store/encoding.h"

namespace geneatlas::query {

class DatabaseSource final : public ExpressionSource {
 public:
  // Holds the summaries at `summary_levels` (ascending, containing 0, each < 5). `db` is
  // shared with the other sections of a DatabaseStore and used from one thread at a time.
  DatabaseSource(std::shared_ptr<const store::Database> db, int section, std::vector<int> summary_levels = {0, 1, 2});

  const atlas::Atlas& atlas() const override { return atlas_; }
  int num_genes() const override { return static_cast<int>(genes_.size()); }
  const std::string& gene_name(int gene) const override { return genes_[gene].name; }
  std::span<const int> summary_levels() const override { return summary_levels_; }
  std::span<const BandSums> band_sums(int gene, int level, QuadRange range) const override;
  std::span<const CountSums> count_sums(int gene, int level, QuadRange range) const override;
  std::span<const std::uint8_t> finest_codes(int gene, QuadRange range) const override;
  std::span<const QuadCounts> finest_counts(int gene, QuadRange range) const override;
  bool has_nonzero_codes() const override { return true; }
  NonzeroCodes nonzero_codes(int gene, std::int64_t level0_quad) const override;
  std::span<const std::uint64_t> nonzero_support(int gene, std::int64_t level0_quad) const override;

  // The database image each gene's data comes from.
  std::int64_t image_of(int gene) const { return genes_[gene].image_id; }
  // Genes whose band sums were computed from level 5 at open (no stored summary).
  int genes_summarized_at_open() const { return summarized_at_open_; }

 private:
  struct Gene {
    std::string name;
    std::int64_t image_id = 0;
    std::vector<std::vector<BandSums>> bands;    // per summary level (index into summary_levels_)
    std::vector<std::vector<CountSums>> counts;  // same
  };
  int level_index(int level) const;
  // Makes level-0 quads [first, last) of `gene` ready at level 5: the gene's stored counts
  // are fetched when it is not the one fetched last, and each level-0 quad is decoded the
  // first time it is asked for.
  void read_finest(int gene, std::int64_t first, std::int64_t last) const;
  void read_finest(int gene, QuadRange finest) const;

  std::shared_ptr<const store::Database> db_;
  int section_;
  atlas::Atlas atlas_;
  std::vector<int> summary_levels_;
  std::vector<Gene> genes_;
  int summarized_at_open_ = 0;
  // The cached gene's stored counts and, per level-0 quad once decoded, its level-5 data.
  mutable int cached_gene_ = -1;
  mutable std::string cached_source_;  // names the image in errors
  mutable std::vector<std::uint8_t> blob_;
  mutable store::EncodedLayout layout_;
  mutable std::vector<std::uint8_t> decoded_;  // per level-0 quad
  mutable std::vector<QuadCounts> counts_buffer_;
  mutable std::vector<std::uint8_t> codes_buffer_;
  mutable std::vector<std::vector<std::uint16_t>> nonzero_positions_;  // per level-0 quad
  mutable std::vector<std::vector<std::uint8_t>> nonzero_codes_;
  mutable std::vector<std::uint64_t> supports_;  // kSupportWords per level-0 quad
  mutable SparseCodes run_;  // one decoded run's, before it is split into its quads
};

// Every section of a database file, opened read-only; a section's summaries are built
// the first time it is asked for.
class DatabaseStore final : public ExpressionStore {
 public:
  explicit DatabaseStore(const std::filesystem::path& file, std::vector<int> summary_levels = {0, 1, 2});
  std::vector<int> sections() const override;
  const ExpressionSource& section(int section) const override;

 private:
  std::shared_ptr<const store::Database> db_;
  std::vector<int> summary_levels_;
  mutable std::mutex mutex_;
  mutable std::map<int, std::unique_ptr<DatabaseSource>> sections_;
};

// The summary a DatabaseSource reads for an image instead of its level-5 counts: the band
// sums at `summary_levels`, computed from the image's counts at level store::kFineLevel
// (`fine`). Whoever computes an image's counts computes this too and stores it with them
// (store::ImageEntry::summaries), e.g. an MPI ingest's workers. Throws geneatlas::Error
// naming `source` for counts at another level or of a count over 16 bits.
store::DerivedSummary query_summary(const store::CountGrid& fine, const std::string& source,
                                    const std::vector<int>& summary_levels = {0, 1, 2});
// What an ingest stores with each image's counts (pipeline::ProcessorOptions::summarize):
// the query_summary at the default levels, the one DatabaseStore reads.
std::vector<store::DerivedSummary> ingest_summaries(const store::CountGrid& fine, const std::string& source);

// Computes and stores in the database (opened read-write) the band sums at
// `summary_levels` of every image with counts that lacks them (an image stored without
// its query_summary), so that a DatabaseSource opens without reading level-5 data.
// Returns the number of images summarized.
int store_query_summaries(store::Database& db, const std::vector<int>& summary_levels = {0, 1, 2});

// Level-5 counts of the store as the query engine's QuadCounts; throws geneatlas::Error
// naming `source` when a count does not fit 16 bits.
std::vector<QuadCounts> to_quad_counts(std::span<const store::CellCounts> counts, const std::string& source);
// An image's level-5 counts as QuadCounts (errors name the database and the image).
std::vector<QuadCounts> image_finest_counts(const store::Database& db, std::int64_t image);

// The genes whose images a section's queries use (store::Database::expressions), in the
// engine's gene order: byte-wise by name (the store sorts case-insensitively).
std::vector<store::ExpressionRef> query_genes(const store::Database& db, int section);

}  // namespace geneatlas::query
