#pragma once
// ExpressionSource and ExpressionStore held in memory: for tests, small databases and as
// the reference the other implementations are compared with.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "geneatlas/query/source.h"

namespace geneatlas::query {

struct GeneCounts {
  std::string name;
  std::vector<QuadCounts> finest;  // one entry per level-5 quad, quad-tree order
};

class InMemorySource final : public QuadMajorSource {
 public:
  // Computes the summaries at `summary_levels` (ascending, containing 0, each < 5).
  // Throws geneatlas::Error when a gene's data has the wrong size or a name repeats.
  InMemorySource(atlas::Atlas atlas, std::vector<GeneCounts> genes,
                 std::vector<int> summary_levels = {0, 1, 2, 3, 4});

  const atlas::Atlas& atlas() const override { return atlas_; }
  int num_genes() const override { return static_cast<int>(genes_.size()); }
  const std::string& gene_name(int gene) const override { return genes_[gene].name; }
  std::span<const int> summary_levels() const override { return summary_levels_; }
  std::span<const BandSums> band_sums(int gene, int level, QuadRange range) const override;
  std::span<const CountSums> count_sums(int gene, int level, QuadRange range) const override;
  std::span<const std::uint8_t> finest_codes(int gene, QuadRange range) const override;
  std::span<const QuadCounts> finest_counts(int gene, QuadRange range) const override;
  bool has_nonzero_codes() const override { return true; }
  NonzeroCodes nonzero_codes(int gene, std::int64_t level0_quad) const override {
    return genes_[gene].nonzero.of(level0_quad);
  }
  std::span<const std::uint64_t> nonzero_support(int gene, std::int64_t level0_quad) const override {
    return genes_[gene].nonzero.support_of(level0_quad);
  }

 private:
  struct Gene {
    std::string name;
    std::vector<QuadCounts> finest;
    GeneSummaries summaries;
    SparseCodes nonzero;
  };
  atlas::Atlas atlas_;
  std::vector<Gene> genes_;
  std::vector<int> summary_levels_;
};

// Sections by number, each with its own source.
class SectionStore final : public ExpressionStore {
 public:
  void add(int section, std::unique_ptr<ExpressionSource> source);
  std::vector<int> sections() const override;
  const ExpressionSource& section(int section) const override;

 private:
  std::map<int, std::unique_ptr<ExpressionSource>> sections_;
};

// Throws geneatlas::Error unless `levels` is ascending, contains 0 and lies in 0..4.
void check_summary_levels(std::span<const int> levels, const std::string& source);

}  // namespace geneatlas::query
