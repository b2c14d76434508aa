#include "geneatlas/query/packed_file.h"

#include <filesystem>
#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "geneatlas/query/query.h"
#include "query/fixtures.h"
#include "geneatlas_test_config.h"

namespace geneatlas::query {
namespace {

std::filesystem::path temp_file(const std::string& name) {
  const auto dir = std::filesystem::path(geneatlas::test::kBinaryDir) / "query_test_files";
  std::filesystem::create_directories(dir);
  return dir / name;
}

void write_file(const std::filesystem::path& file, int n0, const std::vector<GeneCounts>& genes,
                const std::vector<int>& levels, bool with_counts) {
  std::vector<std::string> names;
  for (const GeneCounts& g : genes) names.push_back(g.name);
  PackedFileWriter writer(file, n0, names, levels, with_counts);
  for (int g = static_cast<int>(genes.size()) - 1; g >= 0; --g) writer.write(g, genes[g].finest);
  writer.finish();
  EXPECT_EQ(std::filesystem::file_size(file), writer.file_bytes());
}

TEST(PackedFile, ReadsBackWhatTheInMemorySourceHolds) {
  std::mt19937 rng(9);
  const atlas::Atlas atlas = test::strip_atlas({0, 1});
  const std::vector<GeneCounts> genes = test::adversarial_genes(2, 12, rng);
  const std::vector<int> levels{0, 2, 3};
  const auto file = temp_file("roundtrip.pack");
  write_file(file, 2, genes, levels, true);
  const PackedFileSource packed(atlas, file);
  const InMemorySource memory(atlas, genes, levels);
  ASSERT_EQ(packed.num_genes(), memory.num_genes());
  EXPECT_THAT(std::vector<int>(packed.summary_levels().begin(), packed.summary_levels().end()),
              testing::ElementsAreArray(levels));
  const auto same = [](auto a, auto b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
  };
  for (int g = 0; g < packed.num_genes(); ++g) {
    EXPECT_EQ(packed.gene_name(g), memory.gene_name(g));
    for (int level : levels) {
      const QuadRange all{0, quads_at_level(2, level)};
      EXPECT_TRUE(same(packed.band_sums(g, level, all), memory.band_sums(g, level, all)));
      EXPECT_TRUE(same(packed.count_sums(g, level, all), memory.count_sums(g, level, all)));
    }
    for (std::int64_t q0 = 0; q0 < 2; ++q0) {
      EXPECT_TRUE(same(packed.nonzero_codes(g, q0).positions, memory.nonzero_codes(g, q0).positions));
      EXPECT_TRUE(same(packed.nonzero_codes(g, q0).codes, memory.nonzero_codes(g, q0).codes));
      EXPECT_TRUE(same(packed.nonzero_support(g, q0), memory.nonzero_support(g, q0)));
    }
    const QuadRange part{100, 1500};
    EXPECT_TRUE(same(packed.finest_codes(g, part), memory.finest_codes(g, part)));
    EXPECT_TRUE(same(packed.finest_counts(g, part), memory.finest_counts(g, part)));
  }
  Query q;
  q.regions = {"R1"};
  q.target = GeneTarget{genes[3].name};
  for (Norm norm : {Norm::l1, Norm::chi2}) {
    q.norm = norm;
    const QueryResult a = run_query(packed, q), b = run_query(memory, q);
    ASSERT_EQ(a.matches.size(), b.matches.size());
    for (std::size_t i = 0; i < a.matches.size(); ++i) {
      EXPECT_EQ(a.matches[i].gene, b.matches[i].gene);
      EXPECT_EQ(a.matches[i].error, b.matches[i].error);
    }
  }
  EXPECT_EQ(packed.find_gene(genes[5].name), memory.find_gene(genes[5].name));
  EXPECT_EQ(packed.find_gene("nope"), -1);
}

TEST(PackedFile, WithoutCountsAnswersL1Only) {
  std::mt19937 rng(4);
  const atlas::Atlas atlas = test::strip_atlas({0});
  const auto file = temp_file("l1only.pack");
  write_file(file, 1, test::adversarial_genes(1, 3, rng), {0, 1}, false);
  const PackedFileSource packed(atlas, file);
  Query q;
  q.regions = {"R0"};
  EXPECT_EQ(run_query(packed, q).matches.size(), 3u);
  q.norm = Norm::chi2;
  EXPECT_THROW(run_query(packed, q), Error);
}

TEST(PackedFile, ClearErrors) {
  const atlas::Atlas atlas = test::strip_atlas({0});
  EXPECT_THROW(PackedFileSource(atlas, temp_file("missing.pack")), Error);
  const auto junk = temp_file("junk.pack");
  std::ofstream(junk) << std::string(100, 'x');
  EXPECT_THROW(PackedFileSource(atlas, junk), Error);
  std::mt19937 rng(1);
  const auto good = temp_file("good.pack");
  write_file(good, 1, test::adversarial_genes(1, 2, rng), {0}, true);
  EXPECT_THROW(PackedFileSource(test::strip_atlas({0, 0}), good), Error);  // atlas mismatch
  std::filesystem::resize_file(good, std::filesystem::file_size(good) - 10);
  try {
    PackedFileSource(atlas, good);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr("truncated"));
  }
  EXPECT_THROW(PackedFileWriter(temp_file("bad.pack"), 1, {"b", "a"}, {0}, false), Error);
  EXPECT_THROW(PackedFileWriter(temp_file("bad.pack"), 1, {"a"}, {1, 2}, false), Error);
  PackedFileWriter writer(temp_file("bad.pack"), 1, {"a"}, {0}, false);
  EXPECT_THROW(writer.write(0, std::vector<QuadCounts>(5)), Error);
  EXPECT_THROW(writer.write(1, std::vector<QuadCounts>(1024)), Error);
}

}  // namespace
}  // namespace geneatlas::query
