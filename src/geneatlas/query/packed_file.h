#pragma once
// A packed, memory-mapped file of one section's expression data, so that a database larger
// than RAM can be queried: the engine touches only the pages it reads (summaries, and
// level-5 data of candidate genes). Layout (all little-endian, docs/query.md):
//   header (128 bytes): magic "GAQPACK4", u32 version = 4, u32 flags (1 = with counts),
//     u32 level-0 quads, u32 genes, u32 summary level mask, u32 0, u64 names offset,
//     u64 names bytes, u64 data offset, u64 bytes per gene, u64 sparse offset,
//     u64 sparse bytes, u64 storage order offset, u64 supports offset, then zeros
//   gene names, each ended by '\n', ascending
//   the storage order (region_grouped_order): u32 per position, the level-0 quad stored there
//   per gene, at data offset + gene * bytes per gene (64-byte aligned): band sums
//     (3 x u32 per quad) of each summary level ascending; with counts, count sums
//     (4 x u32 per quad) of each summary level; the sparse index (u64 position of the
//     gene's codes, u32 offset of each level-0 quad's codes, in storage order, and the
//     total); with counts, level-5 counts (4 x u16 per quad, high medium low none)
//   the supports (one bit per level-5 quad, set where the code is non-zero; 128 bytes per
//     level-0 quad), quad-major: for each level-0 quad in storage order, every gene's, so
//     that the search, refining genes in id order a quad at a time, reads forward streams
//   the codes, at sparse offset + position: each gene's u16 positions and u8 codes of its
//     non-zero level-5 codes, in storage order
#include <array>
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "geneatlas/query/source.h"

namespace geneatlas::query {

class PackedFileWriter {
 public:
  // For the level-0 mesh of `atlas`; `gene_names` ascending and unique; `summary_levels`
  // ascending, from 0, below 5. Throws geneatlas::Error when the file cannot be created or
  // the arguments are invalid.
  PackedFileWriter(const std::filesystem::path& file, const atlas::Atlas& atlas,
                   std::vector<std::string> gene_names, std::vector<int> summary_levels,
                   bool with_counts);
  ~PackedFileWriter();
  PackedFileWriter(const PackedFileWriter&) = delete;
  PackedFileWriter& operator=(const PackedFileWriter&) = delete;

  // Writes gene `gene`'s data (any order; every gene once). Throws geneatlas::Error on a
  // size mismatch, a count above 65535 or a failed write.
  void write(int gene, std::span<const QuadCounts> finest);
  // Completes the header and closes the file (the destructor does it too, silently).
  void finish();
  std::uint64_t file_bytes() const;

 private:
  std::filesystem::path file_;
  int fd_ = -1;
  int num_level0_quads_;
  std::vector<std::int32_t> order_;  // storage position -> level-0 quad
  std::vector<int> summary_levels_;
  bool with_counts_;
  std::uint64_t data_offset_ = 0, gene_bytes_ = 0, num_genes_ = 0, supports_offset_ = 0, sparse_offset_ = 0,
                sparse_bytes_ = 0;
  std::array<std::byte, 128> header_{};
  GeneSummaries summaries_;  // reused from gene to gene
  SparseCodes sparse_, stored_;  // quad order, storage order
};

class PackedFileSource final : public QuadMajorSource {
 public:
  // Maps `file`; throws geneatlas::Error when it is not a packed expression file, is
  // truncated, or has a level-0 quad count other than the atlas's. Without counts in the
  // file the chi-squared accessors throw.
  PackedFileSource(atlas::Atlas atlas, const std::filesystem::path& file);
  ~PackedFileSource() override;
  PackedFileSource(const PackedFileSource&) = delete;
  PackedFileSource& operator=(const PackedFileSource&) = delete;

  const atlas::Atlas& atlas() const override { return atlas_; }
  int num_genes() const override { return static_cast<int>(names_.size()); }
  const std::string& gene_name(int gene) const override { return names_[gene]; }
  std::span<const int> summary_levels() const override { return summary_levels_; }
  std::span<const BandSums> band_sums(int gene, int level, QuadRange range) const override;
  std::span<const CountSums> count_sums(int gene, int level, QuadRange range) const override;
  std::span<const std::uint8_t> finest_codes(int gene, QuadRange range) const override;
  std::span<const QuadCounts> finest_counts(int gene, QuadRange range) const override;
  bool has_nonzero_codes() const override { return true; }
  NonzeroCodes nonzero_codes(int gene, std::int64_t level0_quad) const override;
  std::span<const std::uint64_t> nonzero_support(int gene, std::int64_t level0_quad) const override;
  StridedSupports strided_supports(std::int64_t level0_quad) const override;
  std::int64_t level0_storage_rank(std::int64_t level0_quad) const override { return rank_[level0_quad]; }

 private:
  const std::byte* gene_data(int gene) const { return map_ + data_offset_ + gene * gene_bytes_; }
  struct SparseIndex {
    const std::byte* position;  // u64
    const std::byte* offsets;   // u32[level-0 quads + 1]
  };
  SparseIndex sparse_index(int gene) const;
  void require_counts() const;

  atlas::Atlas atlas_;
  std::string file_;
  const std::byte* map_ = nullptr;
  std::size_t map_bytes_ = 0;
  std::vector<std::string> names_;
  std::vector<int> summary_levels_;
  std::vector<std::int32_t> rank_;  // level-0 quad -> storage position
  bool with_counts_ = false;
  std::uint64_t data_offset_ = 0, gene_bytes_ = 0;
  std::vector<std::uint64_t> band_offset_, count_offset_;  // per level 0..4, in a gene block
  std::uint64_t sparse_index_offset_ = 0, counts_offset_ = 0;
  const std::uint64_t* supports_ = nullptr;
  const std::byte* sparse_ = nullptr;
  mutable std::vector<std::uint8_t> codes_buffer_;  // finest_codes decodes into it
};

}  // namespace geneatlas::query
