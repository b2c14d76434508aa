#pragma once
// What the query engine reads: per-gene expression data of one atlas section at the finest
// level (5) and coarse summaries at some of the levels 0..4. The store (SQLite) implements
// ExpressionSource; InMemorySource (memory_source.h) and PackedFileSource (packed_file.h)
// are the implementations for tests and benchmarks. Definitions: docs/query.md.
//
// Quads are numbered in quad-tree order: the level-j ancestor of level-5 quad q is
// q >> (2 * (5 - j)), so the descendants of a level-j quad at level j' > j are a contiguous
// run. A level-j array of a gene has num_level0_quads * 4^j entries.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "geneatlas/atlas/atlas.h"

namespace geneatlas::query {

inline constexpr int kFinestLevel = 5;

// Number of quads at `level` of an atlas with `num_level0_quads` quads at level 0.
constexpr std::int64_t quads_at_level(std::int64_t num_level0_quads, int level) {
  return num_level0_quads << (2 * level);
}

// Expression levels, with the values the L1 norm gives them (paper eq. 3).
enum class Level : std::uint8_t { none = 0, low = 1, medium = 2, high = 3 };

// "high", "medium", "low", "none" (case-insensitive) and back; throws geneatlas::Error
// naming the text for anything else.
Level parse_level(std::string_view name);
const char* level_name(Level level);

// Cells of one level-5 quad at each expression level.
struct QuadCounts {
  std::uint16_t high = 0, medium = 0, low = 0, none = 0;
  std::uint32_t total() const { return std::uint32_t{high} + medium + low + none; }
  std::uint16_t at(Level level) const;
};

// The per-quad average level of paper eq. 3 in units of 1/85 of a level, so that 0..255
// spans none..high and a level-5 quad needs one byte: round(85 * (3h + 2m + l) / N),
// halves rounded up; a quad with no cells (N = 0) has code 0 (no expression detected).
inline constexpr int kCodesPerLevel = 85;
std::uint8_t average_level_code(const QuadCounts& counts);
// The same for counts summed over several quads (CountSums order: high, medium, low, none).
struct CountSums;
std::uint8_t summed_level_code(const CountSums& counts);
constexpr std::uint8_t level_code(Level level) {
  return static_cast<std::uint8_t>(kCodesPerLevel * static_cast<int>(level));
}

// The L1 summary of a coarse quad: for each band i = 0, 1, 2 (codes [85 i, 85 (i + 1)]),
// the sum over its level-5 descendants of clamp(code - 85 i, 0, 85). The three bands of
// one quad add up to its code. docs/query.md proves that the L1 distance of band sums is a
// lower bound of the level-5 L1 error, and exact where the target is constant.
inline constexpr int kBands = 3;
struct BandSums {
  std::array<std::uint32_t, kBands> band{};
};
std::array<std::uint32_t, kBands> code_bands(std::uint8_t code);

// The chi-squared summary of a coarse quad: the cell counts summed over its level-5
// descendants, in the order high, medium, low, none.
struct CountSums {
  std::array<std::uint32_t, 4> count{};
};

// The level-5 codes of one level-0 quad (its kFinestPerLevel0 level-5 quads) without the
// zeros: the positions inside the quad (q mod kFinestPerLevel0, ascending) of the non-zero
// codes, and those codes. At ~1 cell per level-5 quad most codes are 0, so this takes far
// fewer bytes than the dense codes (3 per non-zero code).
inline constexpr int kFinestPerLevel0 = 1 << (2 * kFinestLevel);
struct NonzeroCodes {
  std::span<const std::uint16_t> positions;
  std::span<const std::uint8_t> codes;
};

// Non-zero codes of every level-0 quad of one gene, for sources to hold: those of quad q
// are entries offsets[q] .. offsets[q + 1] - 1; support words 16 q .. 16 q + 15 have bit k
// of word w set where level-5 quad 64 w + k of quad q has a non-zero code.
inline constexpr int kSupportWords = kFinestPerLevel0 / 64;
struct SparseCodes {
  std::vector<std::uint32_t> offsets;
  std::vector<std::uint16_t> positions;
  std::vector<std::uint8_t> codes;
  std::vector<std::uint64_t> support;
  NonzeroCodes of(std::int64_t level0_quad) const;
  std::span<const std::uint64_t> support_of(std::int64_t level0_quad) const {
    return std::span(support).subspan(level0_quad * kSupportWords, kSupportWords);
  }
};
void sparse_codes(std::span<const std::uint8_t> finest_codes, SparseCodes& out);

// The supports of one level-0 quad of every gene, at a fixed stride.
struct StridedSupports {
  const std::uint64_t* first = nullptr;
  std::int64_t gene_stride_words = 0;
};

// A run of quads [first, first + count) at one level.
struct QuadRange {
  std::int64_t first = 0;
  std::int64_t count = 0;
};

// One atlas section's expression data. Gene ids are 0 .. num_genes() - 1 in ascending
// byte-wise order of their names, which are unique; the engine breaks ties by gene id.
// The spans returned stay valid until the next call on the same object (an
// implementation may decode into one buffer); the engine copies what it keeps. The ranges
// asked for always lie inside the level's array. Implementations throw geneatlas::Error
// when the data cannot be read.
class ExpressionSource {
 public:
  virtual ~ExpressionSource() = default;

  // The level-0 atlas of this section: region table and mesh.quad_regions.
  virtual const atlas::Atlas& atlas() const = 0;
  virtual int num_genes() const = 0;
  virtual const std::string& gene_name(int gene) const = 0;
  // Levels (ascending, a subset of 0..4 that includes 0) that have band and count sums.
  virtual std::span<const int> summary_levels() const = 0;

  virtual std::span<const BandSums> band_sums(int gene, int level, QuadRange range) const = 0;
  virtual std::span<const CountSums> count_sums(int gene, int level, QuadRange range) const = 0;
  // Level-5 data: average level codes (L1) and cell counts (chi-squared).
  virtual std::span<const std::uint8_t> finest_codes(int gene, QuadRange range) const = 0;
  virtual std::span<const QuadCounts> finest_counts(int gene, QuadRange range) const = 0;

  // Optional, for the first pass over all genes: the level-`level` band (count) sums of
  // every gene at one quad, indexed by gene id, where the source holds that level in memory
  // quad by quad (valid as long as the source); an empty span where it does not (the engine
  // then reads gene by gene).
  virtual std::span<const BandSums> band_sums_of_all_genes(int level, std::int64_t quad) const;
  virtual std::span<const CountSums> count_sums_of_all_genes(int level, std::int64_t quad) const;
  // Optional: a gene's level-5 codes of one level-0 quad without the zeros (same values as
  // finest_codes), where the source holds them so; such a source returns true from
  // has_nonzero_codes(). The engine then computes level-5 L1 errors from these.
  virtual bool has_nonzero_codes() const { return false; }
  virtual NonzeroCodes nonzero_codes(int gene, std::int64_t level0_quad) const;
  // The same quad's support (kSupportWords words, SparseCodes::support), without the codes.
  virtual std::span<const std::uint64_t> nonzero_support(int gene, std::int64_t level0_quad) const;
  // Optional: where the source holds the supports of one level-0 quad of every gene at a
  // fixed stride (valid as long as the source): gene g's is at first + g * gene_stride_words.
  // Default: none (first = nullptr); the engine then calls nonzero_support.
  virtual StridedSupports strided_supports(std::int64_t /*level0_quad*/) const { return {}; }

  // Optional: where the source keeps level-0 quad `level0_quad` among a gene's level-0 quads
  // (0 .. num_level0_quads() - 1, a permutation). The search reads a gene's quads in this
  // order, so a source that keeps each region's quads together (region_grouped_order) is read
  // as one forward stream per gene. Default: quad order.
  virtual std::int64_t level0_storage_rank(std::int64_t level0_quad) const { return level0_quad; }

  int num_level0_quads() const { return atlas().mesh.num_quads(); }
  // Id of the gene named `name` (exact, case-sensitive), or -1. Binary search on the order.
  int find_gene(const std::string& name) const;
};

// The sections of a database.
class ExpressionStore {
 public:
  virtual ~ExpressionStore() = default;
  virtual std::vector<int> sections() const = 0;
  // Throws geneatlas::Error naming the section when the store does not hold it.
  virtual const ExpressionSource& section(int section) const = 0;
};

// Level-0 summaries of every gene, quad-major (the engine's first pass streams them), for
// sources to hold. build() reads them through the source's per-gene accessors.
class QuadMajorLevel0 {
 public:
  void build(const ExpressionSource& source, bool with_counts);
  std::span<const BandSums> bands(std::int64_t quad) const;
  std::span<const CountSums> counts(std::int64_t quad) const;

 private:
  std::size_t genes_ = 0;
  std::vector<BandSums> bands_;
  std::vector<CountSums> counts_;
};

// A source that holds its level-0 summaries quad-major in memory and answers the engine's
// first pass from them. An implementation calls build_quad_major_level0() once its per-gene
// accessors work.
class QuadMajorSource : public ExpressionSource {
 public:
  std::span<const BandSums> band_sums_of_all_genes(int level, std::int64_t quad) const override {
    return level == 0 ? level0_.bands(quad) : std::span<const BandSums>{};
  }
  std::span<const CountSums> count_sums_of_all_genes(int level, std::int64_t quad) const override {
    return level == 0 ? level0_.counts(quad) : std::span<const CountSums>{};
  }

 protected:
  void build_quad_major_level0(bool with_counts) { level0_.build(*this, with_counts); }

 private:
  QuadMajorLevel0 level0_;
};

// Summaries of one gene computed from its level-5 data, for implementations and tests:
// levels[j] has quads_at_level(n0, j) entries for j = 0..4.
struct GeneSummaries {
  std::vector<std::uint8_t> codes;  // level 5
  std::array<std::vector<BandSums>, kFinestLevel> bands;
  std::array<std::vector<CountSums>, kFinestLevel> counts;
};
GeneSummaries summarize(std::span<const QuadCounts> finest, int num_level0_quads);
// The same into `out`, reusing its memory (for writers that summarize many genes).
void summarize(std::span<const QuadCounts> finest, int num_level0_quads, GeneSummaries& out);

}  // namespace geneatlas::query
