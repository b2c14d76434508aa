#include "geneatlas/query/query.h"

#include <algorithm>
#include <map>
#include <cmath>
#include <memory>
#include <random>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "query/fixtures.h"

namespace geneatlas::query {
namespace {

constexpr std::int64_t kQuadsPerLevel0 = 1024;

std::vector<QuadCounts> filled(int n0, const std::vector<QuadCounts>& per_level0_quad) {
  std::vector<QuadCounts> out;
  for (int q = 0; q < n0; ++q) out.insert(out.end(), kQuadsPerLevel0, per_level0_quad[q]);
  return out;
}

// alpha: one high cell per level-5 quad of quad 0; beta: one medium cell there and one high
// cell in quad 1; gamma: no cells in quad 0.
InMemorySource hand_made() {
  std::vector<GeneCounts> genes;
  genes.push_back({"gamma", filled(2, {{}, {0, 0, 0, 2}})});
  genes.push_back({"alpha", filled(2, {{1, 0, 0, 0}, {}})});
  genes.push_back({"beta", filled(2, {{0, 1, 0, 0}, {1, 0, 0, 0}})});
  return InMemorySource(test::strip_atlas({0, 1}), std::move(genes));
}

std::vector<std::pair<std::string, double>> answer(const QueryResult& r) {
  std::vector<std::pair<std::string, double>> out;
  for (const Match& m : r.matches) out.emplace_back(m.gene, m.error);
  return out;
}

using testing::ElementsAre;
using testing::Pair;

Query query_on(std::vector<std::string> regions, Target target, Norm norm) {
  Query q;
  q.section = 3;
  q.regions = std::move(regions);
  q.target = std::move(target);
  q.norm = norm;
  return q;
}

TEST(RunQuery, HandComputedAnswersBothEngines) {
  const InMemorySource source = hand_made();
  for (bool exhaustive : {true, false}) {
    Query q = query_on({"R0"}, UniformTarget{Level::high}, Norm::l1);
    q.exhaustive = exhaustive;
    EXPECT_THAT(answer(run_query(source, q)),
                ElementsAre(Pair("alpha", 0.0), Pair("beta", 1024.0), Pair("gamma", 3072.0)));
    // chi2 with a uniform target: a quad without cells adds nothing, so gamma ties alpha.
    q.norm = Norm::chi2;
    EXPECT_THAT(answer(run_query(source, q)),
                ElementsAre(Pair("alpha", 0.0), Pair("gamma", 0.0), Pair("beta", 2048.0)));
    q.target = GeneTarget{"alpha"};
    EXPECT_THAT(answer(run_query(source, q)), ElementsAre(Pair("gamma", 1024.0), Pair("beta", 2048.0)));
    q.norm = Norm::l1;
    EXPECT_THAT(answer(run_query(source, q)), ElementsAre(Pair("beta", 1024.0), Pair("gamma", 3072.0)));
    q.top_k = 1;
    EXPECT_THAT(answer(run_query(source, q)), ElementsAre(Pair("beta", 1024.0)));
    // Painted: high on the first level-1 quad of quad 0, none on the rest of R0.
    q = query_on({"R0"}, PaintedTarget{{{{1, {0}}, Level::high}}, Level::none}, Norm::l1);
    q.exhaustive = exhaustive;
    EXPECT_THAT(answer(run_query(source, q)),
                ElementsAre(Pair("gamma", 768.0), Pair("beta", 256.0 + 768 * 2), Pair("alpha", 768.0 * 3)));
  }
}

TEST(RunQuery, TiesByNameAndTargetLeftOut) {
  std::vector<GeneCounts> genes;
  for (const char* name : {"d", "b", "c", "a"}) genes.push_back({name, filled(1, {{1, 2, 0, 0}})});
  const InMemorySource source(test::strip_atlas({0}), std::move(genes));
  for (bool exhaustive : {true, false}) {
    Query q = query_on({"R0"}, GeneTarget{"b"}, Norm::chi2);
    q.exhaustive = exhaustive;
    EXPECT_THAT(answer(run_query(source, q)), ElementsAre(Pair("a", 0.0), Pair("c", 0.0), Pair("d", 0.0)));
  }
}

TEST(RunQuery, ClearErrors) {
  SectionStore store;
  store.add(3, std::make_unique<InMemorySource>(hand_made()));
  const auto expect_error = [&](const Query& q, const std::string& message) {
    try {
      run_query(store, q);
      ADD_FAILURE() << "no error for " << message;
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), testing::HasSubstr(message));
    }
  };
  Query q = query_on({"R0"}, UniformTarget{}, Norm::l1);
  q.section = 4;
  expect_error(q, "unknown section 4");
  expect_error(query_on({"hippocampus"}, UniformTarget{}, Norm::l1), "no region named \"hippocampus\"");
  expect_error(query_on({"R0"}, GeneTarget{"delta"}, Norm::chi2), "no gene named \"delta\"");
  q = query_on({}, UniformTarget{}, Norm::l1);
  q.painted = {{3, {}}};
  expect_error(q, "no quads are painted");
  q = query_on({}, UniformTarget{}, Norm::l1);
  expect_error(q, "give a region name or a painted set");
  q = query_on({"R0"}, UniformTarget{}, Norm::l1);
  q.top_k = 0;
  expect_error(q, "top k must be at least 1");
  q.top_k = -3;
  expect_error(q, "top k must be at least 1");
  expect_error(query_on({"R0"}, PaintedTarget{{{{0, {1}}, Level::high}}, Level::none}, Norm::l1),
               "no stroke touches the query region");
  expect_error(query_on({"R0"}, PaintedTarget{{{{0, {}}, Level::high}}, Level::none}, Norm::l1),
               "no quads are painted");
  expect_error(query_on({"R0"}, PaintedTarget{{{{2, {99}}, Level::high}}, Level::none}, Norm::l1),
               "quad 99 is outside level 2");
}

TEST(RunQuery, ExactSummariesAnswerUniformAndCoarselyPaintedL1WithoutLevel5Reads) {
  std::mt19937 rng(2);
  const InMemorySource source(test::strip_atlas({0, 1, 0}), test::adversarial_genes(3, 20, rng));
  Query q = query_on({"R0"}, UniformTarget{Level::medium}, Norm::l1);
  const QueryResult multi = run_query(source, q);
  EXPECT_EQ(multi.stats.genes_at_level[0], 20);
  EXPECT_EQ(multi.stats.genes_at_level[5], 0);
  EXPECT_EQ(multi.stats.finest_bytes_read, 0);
  EXPECT_EQ(multi.stats.region_quads, 2048);
  q.exhaustive = true;
  const QueryResult full = run_query(source, q);
  EXPECT_EQ(full.stats.genes_at_level[5], 20);
  // Sparse level 5 (InMemorySource holds it): per level-0 quad its offset (4 bytes) and
  // support (128), and 1 byte per non-zero code.
  std::int64_t sparse_bytes = 0;
  for (int g = 0; g < 20; ++g)
    for (std::int64_t q0 : {0, 2}) sparse_bytes += 4 + 128 + static_cast<std::int64_t>(source.nonzero_codes(g, q0).codes.size());
  EXPECT_EQ(full.stats.finest_bytes_read, sparse_bytes);
  EXPECT_EQ(answer(multi), answer(full));
  // Painted on level-2 quads: exact from level 2 on.
  q = query_on({"R0"}, PaintedTarget{{{{2, {1, 2, 40}}, Level::high}}, Level::low}, Norm::l1);
  const QueryResult painted = run_query(source, q);
  EXPECT_EQ(painted.stats.genes_at_level[5], 0);
  EXPECT_GT(painted.stats.genes_at_level[2], 0);
  q.exhaustive = true;
  EXPECT_EQ(answer(painted), answer(run_query(source, q)));
}

// An independent evaluation of a random query: region and target per level-5 quad straight
// from the query, errors from the reference formulas.
struct Reference {
  std::vector<std::int64_t> quads;
  std::vector<int> target_levels;  // uniform and painted targets
};

Reference reference_plan(const atlas::Atlas& atlas, const std::vector<std::vector<int>>& named_ids,
                         const Query& q) {
  Reference ref;
  const std::int64_t n5 = atlas.mesh.num_quads() * kQuadsPerLevel0;
  const auto in_set = [](const QuadSet& s, std::int64_t q5) {
    return std::find(s.quads.begin(), s.quads.end(), q5 >> (2 * (5 - s.level))) != s.quads.end();
  };
  for (std::int64_t q5 = 0; q5 < n5; ++q5) {
    bool named = false, painted = false;
    for (const auto& ids : named_ids)
      named = named || std::find(ids.begin(), ids.end(), atlas.mesh.quad_regions[q5 / kQuadsPerLevel0]) != ids.end();
    for (const QuadSet& s : q.painted) painted = painted || in_set(s, q5);
    const bool in = q.regions.empty() ? painted : q.painted.empty() ? named : named && painted;
    if (!in) continue;
    ref.quads.push_back(q5);
    int level = 0;
    if (const auto* u = std::get_if<UniformTarget>(&q.target)) level = static_cast<int>(u->level);
    if (const auto* p = std::get_if<PaintedTarget>(&q.target)) {
      level = static_cast<int>(p->background);
      for (const PaintStroke& s : p->strokes)
        if (in_set(s.quads, q5)) level = static_cast<int>(s.level);
    }
    ref.target_levels.push_back(level);
  }
  return ref;
}

std::vector<std::pair<double, std::string>> reference_answer(const std::vector<GeneCounts>& genes,
                                                             const Reference& ref, const Query& q) {
  const GeneCounts* target = nullptr;
  if (const auto* g = std::get_if<GeneTarget>(&q.target))
    for (const GeneCounts& gene : genes)
      if (gene.name == g->gene) target = &gene;
  std::vector<std::pair<double, std::string>> all;
  for (const GeneCounts& gene : genes) {
    if (&gene == target) continue;
    std::vector<int> codes;
    std::vector<std::array<double, 4>> counts;
    for (std::size_t i = 0; i < ref.quads.size(); ++i) {
      const QuadCounts& own = gene.finest[ref.quads[i]];
      if (target) {
        const QuadCounts& t = target->finest[ref.quads[i]];
        codes.push_back(average_level_code(t));
        counts.push_back({double(t.high), double(t.medium), double(t.low), double(t.none)});
      } else {
        codes.push_back(85 * ref.target_levels[i]);
        std::array<double, 4> c{};
        c[3 - ref.target_levels[i]] = own.high + own.medium + own.low + own.none;
        counts.push_back(c);
      }
    }
    all.emplace_back(q.norm == Norm::l1 ? test::reference_l1(gene.finest, ref.quads, codes)
                                        : test::reference_chi2(gene.finest, ref.quads, counts),
                     gene.name);
  }
  std::sort(all.begin(), all.end());
  all.resize(std::min<std::size_t>(all.size(), q.top_k));
  return all;
}

std::vector<std::int64_t> random_quads(std::mt19937& rng, std::int64_t n, int count) {
  std::vector<std::int64_t> quads;
  for (int i = 0; i < count; ++i) quads.push_back(std::uniform_int_distribution<std::int64_t>(0, n - 1)(rng));
  return quads;
}

QuadSet random_set(std::mt19937& rng, int n0) {
  QuadSet s;
  s.level = std::uniform_int_distribution<int>(0, 5)(rng);
  const std::int64_t n = std::int64_t{n0} << (2 * s.level);
  s.quads = random_quads(rng, n, std::uniform_int_distribution<int>(1, s.level < 3 ? 3 : 60)(rng));
  if (s.level >= 3 && rng() % 2) {  // a contiguous blob, cutting coarse quads
    const std::int64_t first = std::uniform_int_distribution<std::int64_t>(0, n - 1)(rng);
    for (std::int64_t q = first; q < std::min(n, first + 300); ++q) s.quads.push_back(q);
  }
  return s;
}

// Forwards every accessor to another source; the test sources below change some of them.
class ForwardingSource : public ExpressionSource {
 public:
  explicit ForwardingSource(const ExpressionSource& s) : s_(s) {}
  const atlas::Atlas& atlas() const override { return s_.atlas(); }
  int num_genes() const override { return s_.num_genes(); }
  const std::string& gene_name(int g) const override { return s_.gene_name(g); }
  std::span<const int> summary_levels() const override { return s_.summary_levels(); }
  std::span<const BandSums> band_sums(int g, int l, QuadRange r) const override { return s_.band_sums(g, l, r); }
  std::span<const CountSums> count_sums(int g, int l, QuadRange r) const override { return s_.count_sums(g, l, r); }
  std::span<const std::uint8_t> finest_codes(int g, QuadRange r) const override { return s_.finest_codes(g, r); }
  std::span<const QuadCounts> finest_counts(int g, QuadRange r) const override { return s_.finest_counts(g, r); }
  std::span<const BandSums> band_sums_of_all_genes(int l, std::int64_t q) const override { return s_.band_sums_of_all_genes(l, q); }
  std::span<const CountSums> count_sums_of_all_genes(int l, std::int64_t q) const override { return s_.count_sums_of_all_genes(l, q); }
  bool has_nonzero_codes() const override { return s_.has_nonzero_codes(); }
  NonzeroCodes nonzero_codes(int g, std::int64_t q) const override { return s_.nonzero_codes(g, q); }
  std::span<const std::uint64_t> nonzero_support(int g, std::int64_t q) const override { return s_.nonzero_support(g, q); }

 private:
  const ExpressionSource& s_;
};

// The same data without quad-major level-0 summaries and sparse level-5 codes, so the
// engine reads gene by gene and level 5 densely.
class PerGeneOnly final : public ForwardingSource {
 public:
  using ForwardingSource::ForwardingSource;
  std::span<const BandSums> band_sums_of_all_genes(int, std::int64_t) const override { return {}; }
  std::span<const CountSums> count_sums_of_all_genes(int, std::int64_t) const override { return {}; }
  bool has_nonzero_codes() const override { return false; }
};

// The same data claiming to store each gene's level-0 quads in reverse order, so the engine
// visits them in that order.
class ReverseStorageOrder final : public ForwardingSource {
 public:
  using ForwardingSource::ForwardingSource;
  std::int64_t level0_storage_rank(std::int64_t q) const override { return num_level0_quads() - 1 - q; }
};

// The same data with every gene's supports of one level-0 quad in a row (as the packed file
// keeps them), so the engine refines a gene target's candidates in batches.
class StridedSupportsCopy final : public ForwardingSource {
 public:
  explicit StridedSupportsCopy(const ExpressionSource& s) : ForwardingSource(s) {
    const int n0 = s.num_level0_quads(), genes = s.num_genes();
    supports_.resize(std::size_t(n0) * genes * kSupportWords);
    for (int q = 0; q < n0; ++q)
      for (int g = 0; g < genes; ++g) {
        const auto support = s.nonzero_support(g, q);
        std::copy(support.begin(), support.end(), supports_.begin() + (std::size_t(q) * genes + g) * kSupportWords);
      }
  }
  std::span<const std::uint64_t> nonzero_support(int g, std::int64_t q) const override {
    return std::span(supports_).subspan((std::size_t(q) * num_genes() + g) * kSupportWords, kSupportWords);
  }
  StridedSupports strided_supports(std::int64_t q) const override {
    return {supports_.data() + std::size_t(q) * num_genes() * kSupportWords, kSupportWords};
  }

 private:
  std::vector<std::uint64_t> supports_;
};

// The level-j comparison (Query::level < 5) against the definition computed here from the
// level-5 counts: per level-j quad meeting the region, the sums over its part in the region.
TEST(RunQuery, ComparingAtACoarserLevelMatchesTheDefinition) {
  std::mt19937 rng(31);
  const Level levels[] = {Level::none, Level::low, Level::medium, Level::high};
  int compared = 0;
  for (int dataset = 0; dataset < 10; ++dataset) {
    const std::vector<int> region_of{0, 1, 0};
    const atlas::Atlas atlas = test::strip_atlas(region_of);
    const std::vector<GeneCounts> genes = test::adversarial_genes(3, 12, rng);
    const InMemorySource source(atlas, genes, {0, 2});
    for (int trial = 0; trial < 30; ++trial) {
      Query q;
      q.level = std::uniform_int_distribution<int>(0, 4)(rng);
      q.norm = rng() % 2 ? Norm::l1 : Norm::chi2;
      q.top_k = std::uniform_int_distribution<int>(1, 12)(rng);
      q.regions = {trial % 2 ? "R0" : "R1"};
      if (trial % 3 == 0) q.painted.push_back(random_set(rng, 3));
      const GeneCounts* target_gene = nullptr;
      switch (trial % 3) {
        case 0: q.target = UniformTarget{levels[rng() % 4]}; break;
        case 1: {
          PaintedTarget p;
          p.background = levels[rng() % 4];
          p.strokes.push_back({random_set(rng, 3), levels[rng() % 4]});
          q.target = p;
          break;
        }
        default: target_gene = &genes[rng() % genes.size()]; q.target = GeneTarget{target_gene->name};
      }
      QueryResult got;
      try {
        got = run_query(source, q);
      } catch (const Error&) {  // painted outside the region, or a stroke missing it
        continue;
      }
      const Reference ref = reference_plan(atlas, {{trial % 2 ? 0 : 1}}, q);
      const int shift = 2 * (5 - q.level);
      using Sums = std::array<std::int64_t, 4>;
      const auto code = [](const Sums& c) {
        const std::int64_t n = c[0] + c[1] + c[2] + c[3], w = 3 * c[0] + 2 * c[1] + c[2];
        return n == 0 ? std::int64_t{0} : (170 * w + n) / (2 * n);
      };
      std::vector<std::pair<double, std::string>> expected;
      for (const GeneCounts& gene : genes) {
        if (&gene == target_gene) continue;
        std::map<std::int64_t, Sums> x, y;
        std::map<std::int64_t, std::pair<std::int64_t, std::int64_t>> painted_codes;  // sum, quads
        for (std::size_t i = 0; i < ref.quads.size(); ++i) {
          const std::int64_t cell = ref.quads[i] >> shift;
          const QuadCounts& c = gene.finest[ref.quads[i]];
          Sums& sx = x[cell];
          sx[0] += c.high, sx[1] += c.medium, sx[2] += c.low, sx[3] += c.none;
          Sums& sy = y[cell];
          if (target_gene) {
            const QuadCounts& t = target_gene->finest[ref.quads[i]];
            sy[0] += t.high, sy[1] += t.medium, sy[2] += t.low, sy[3] += t.none;
          } else {
            sy[3 - ref.target_levels[i]] += c.high + c.medium + c.low + c.none;
            painted_codes[cell].first += 85 * ref.target_levels[i];
            ++painted_codes[cell].second;
          }
        }
        double error = 0;
        for (const auto& [cell, sx] : x) {
          const Sums& sy = y[cell];
          if (q.norm == Norm::l1) {
            const auto& [sum, n] = painted_codes[cell];
            const std::int64_t target = target_gene ? code(sy) : (2 * sum + n) / (2 * n);
            error += std::abs(code(sx) - target) / 85.0;
          } else {
            for (int c = 0; c < 4; ++c)
              if (sx[c] + sy[c] > 0) error += double(sx[c] - sy[c]) * double(sx[c] - sy[c]) / double(sx[c] + sy[c]);
          }
        }
        expected.emplace_back(error, gene.name);
      }
      std::sort(expected.begin(), expected.end());
      expected.resize(std::min<std::size_t>(expected.size(), q.top_k));
      ASSERT_EQ(got.matches.size(), expected.size());
      for (std::size_t i = 0; i < expected.size(); ++i)
        EXPECT_NEAR(got.matches[i].error, expected[i].first, 1e-9 * std::max(1.0, expected[i].first))
            << "dataset " << dataset << " trial " << trial << " level " << q.level;
      ++compared;
    }
  }
  EXPECT_GT(compared, 150);
  Query q;
  q.regions = {"R0"};
  q.level = 6;
  EXPECT_THROW(run_query(InMemorySource(test::strip_atlas({0}), {}, {0}), q), Error);
}

// More genes than one batch, so that several batches run and the threshold falls between them.
TEST(RunQuery, GeneTargetsRefinedInBatchesEqualTheFullScan) {
  std::mt19937 rng(77);
  const atlas::Atlas atlas = test::strip_atlas({0, 1, 0});
  const std::vector<GeneCounts> genes = test::adversarial_genes(3, 150, rng);
  const InMemorySource source(atlas, genes, {0});
  const StridedSupportsCopy strided(source);
  int pruned = 0;
  for (int trial = 0; trial < 150; ++trial) {
    Query q;
    q.top_k = std::uniform_int_distribution<int>(1, 40)(rng);
    if (trial % 3 != 2) q.regions.push_back(trial % 3 == 0 ? "R0" : "R1");
    if (trial % 3 != 0) q.painted.push_back(random_set(rng, 3));
    q.target = GeneTarget{genes[rng() % genes.size()].name};
    q.exhaustive = true;
    QueryResult full;
    try {
      full = run_query(source, q);
    } catch (const Error&) {  // a painted set outside the named region
      continue;
    }
    q.exhaustive = false;
    const QueryResult batched = run_query(strided, q);
    ASSERT_EQ(answer(batched), answer(full)) << "trial " << trial;
    pruned += batched.stats.genes_at_level[5] < full.stats.genes_at_level[5];
  }
  EXPECT_GT(pruned, 50);
}

TEST(RunQuery, MultiresolutionEqualsFullScanAndReferenceOnRandomQueries) {
  std::mt19937 rng(2026);
  const Level levels[] = {Level::none, Level::low, Level::medium, Level::high};
  int compared = 0, errors = 0, nonempty = 0;
  for (int dataset = 0; dataset < 30; ++dataset) {
    const int n0 = std::uniform_int_distribution<int>(1, 3)(rng);
    std::vector<int> region_of;
    for (int q = 0; q < n0; ++q) region_of.push_back(std::uniform_int_distribution<int>(0, 2)(rng));
    const atlas::Atlas atlas = test::strip_atlas(region_of);
    const int num_genes = std::uniform_int_distribution<int>(8, 20)(rng);
    const std::vector<GeneCounts> genes = test::adversarial_genes(n0, num_genes, rng);
    std::vector<int> summary_levels{0};
    for (int level = 1; level < 5; ++level)
      if (rng() % 2) summary_levels.push_back(level);
    const InMemorySource source(atlas, genes, summary_levels);
    const PerGeneOnly per_gene(source);
    const ReverseStorageOrder reversed(source);
    const StridedSupportsCopy strided(source);
    for (int trial = 0; trial < 100; ++trial) {
      Query q;
      q.norm = rng() % 2 ? Norm::l1 : Norm::chi2;
      q.top_k = std::uniform_int_distribution<int>(1, 25)(rng);
      const int region_kind = std::uniform_int_distribution<int>(0, 2)(rng);
      std::vector<std::vector<int>> named_ids;
      if (region_kind != 1) {
        const int id = region_of[std::uniform_int_distribution<int>(0, n0 - 1)(rng)];
        const int form = std::uniform_int_distribution<int>(0, 2)(rng);
        if (form == 2) {
          q.regions.push_back(fmt::format("Structure {}", id % 2));
          std::vector<int> ids;
          for (int r : region_of)
            if (r % 2 == id % 2) ids.push_back(r);
          named_ids.push_back(ids);
        } else {
          q.regions.push_back(form == 0 ? fmt::format("region {}", id) : fmt::format("r{}", id));
          named_ids.push_back({id});
        }
      }
      if (region_kind != 0)
        for (int i = std::uniform_int_distribution<int>(1, 3)(rng); i > 0; --i) q.painted.push_back(random_set(rng, n0));
      const int target_kind = std::uniform_int_distribution<int>(0, 2)(rng);
      if (target_kind == 0) {
        q.target = UniformTarget{levels[rng() % 4]};
      } else if (target_kind == 1) {
        PaintedTarget p;
        p.background = levels[rng() % 4];
        for (int i = std::uniform_int_distribution<int>(1, 3)(rng); i > 0; --i)
          p.strokes.push_back({random_set(rng, n0), levels[rng() % 4]});
        q.target = p;
      } else {
        q.target = GeneTarget{genes[rng() % genes.size()].name};
      }
      QueryResult full, multi;
      try {
        q.exhaustive = true;
        full = run_query(source, q);
      } catch (const Error&) {
        q.exhaustive = false;
        EXPECT_THROW(run_query(source, q), Error);
        ++errors;
        continue;
      }
      q.exhaustive = false;
      multi = run_query(source, q);
      ASSERT_EQ(answer(multi), answer(full)) << "dataset " << dataset << " trial " << trial;
      if (trial % 4 == 0) {
        const QueryResult gene_by_gene = run_query(per_gene, q);
        ASSERT_EQ(answer(gene_by_gene), answer(full)) << "dataset " << dataset << " trial " << trial;
        EXPECT_EQ(gene_by_gene.stats.genes_at_level[0], multi.stats.genes_at_level[0]);
      }
      if (trial % 4 == 2 || std::holds_alternative<GeneTarget>(q.target)) {
        ASSERT_EQ(answer(run_query(strided, q)), answer(full)) << "dataset " << dataset << " trial " << trial;
      }
      if (trial % 4 == 1) {
        ASSERT_EQ(answer(run_query(reversed, q)), answer(full)) << "dataset " << dataset << " trial " << trial;
        q.exhaustive = true;
        ASSERT_EQ(answer(run_query(reversed, q)), answer(full)) << "dataset " << dataset << " trial " << trial;
        q.exhaustive = false;
      }
      ++compared;
      nonempty += multi.stats.genes_at_level[5] < full.stats.genes_at_level[5];
      const auto expected = reference_answer(genes, reference_plan(atlas, named_ids, q), q);
      ASSERT_EQ(expected.size(), full.matches.size());
      for (std::size_t i = 0; i < expected.size(); ++i) {
        const double tolerance = 1e-9 * std::max(1.0, expected[i].first);
        EXPECT_NEAR(full.matches[i].error, expected[i].first, tolerance) << "dataset " << dataset << " trial " << trial;
        const bool tied = (i > 0 && std::abs(expected[i - 1].first - expected[i].first) <= tolerance) ||
                          (i + 1 < expected.size() && std::abs(expected[i + 1].first - expected[i].first) <= tolerance);
        if (!tied || q.norm == Norm::l1) {
          EXPECT_EQ(full.matches[i].gene, expected[i].second) << dataset << " " << trial;
        }
      }
    }
  }
  EXPECT_GT(compared, 2000);
  EXPECT_GT(nonempty, compared / 4);  // the search skipped level-5 work in many queries
  EXPECT_LT(errors, 500);
}

}  // namespace
}  // namespace geneatlas::query
