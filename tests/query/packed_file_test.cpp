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

void write_file(const std::filesystem::path& file, const atlas::Atlas& atlas, const std::vector<GeneCounts>& genes,
                const std::vector<int>& levels, bool with_counts) {
  std::vector<std::string> names;
  for (const GeneCounts& g : genes) names.push_back(g.name);
  PackedFileWriter writer(file, atlas, names, levels, with_counts);
  for (int g = static_cast<int>(genes.size()) - 1; g >= 0; --g) writer.write(g, genes[g].finest);
  writer.finish();
  EXPECT_EQ(std::filesystem::file_size(file), writer.file_bytes());
}

TEST(PackedFile, ReadsBackWhatTheInMemorySourceHolds) {
  std::mt19937 rng(9);
  // Regions 1, 0, 1: the file stores the quads in the order 1, 0, 2.
  const atlas::Atlas atlas = test::strip_atlas({1, 0, 1});
  const int n0 = 3;
  const std::vector<GeneCounts> genes = test::adversarial_genes(n0, 12, rng);
  const std::vector<int> levels{0, 2, 3};
  const auto file = temp_file("roundtrip.pack");
  write_file(file, atlas, genes, levels, true);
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
      const QuadRange all{0, quads_at_level(n0, level)};
      EXPECT_TRUE(same(packed.band_sums(g, level, all), memory.band_sums(g, level, all)));
      EXPECT_TRUE(same(packed.count_sums(g, level, all), memory.count_sums(g, level, all)));
    }
    for (std::int64_t q0 = 0; q0 < n0; ++q0) {
      EXPECT_TRUE(same(packed.nonzero_codes(g, q0).positions, memory.nonzero_codes(g, q0).positions));
      EXPECT_TRUE(same(packed.nonzero_codes(g, q0).codes, memory.nonzero_codes(g, q0).codes));
      EXPECT_TRUE(same(packed.nonzero_support(g, q0), memory.nonzero_support(g, q0)));
    }
    const QuadRange part{100, 2500};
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

TEST(PackedFile, StoresEachRegionsQuadsConsecutively) {
  std::mt19937 rng(5);
  const atlas::Atlas atlas = test::strip_atlas({2, 0, 1, 0, 2, 1, 0});
  const auto file = temp_file("grouped.pack");
  write_file(file, atlas, test::adversarial_genes(7, 2, rng), {0}, false);
  const PackedFileSource packed(atlas, file);
  std::vector<std::int64_t> quad_at(7, -1);
  for (std::int64_t q = 0; q < 7; ++q) quad_at[packed.level0_storage_rank(q)] = q;
  // Region 0 first (quads 1, 3, 6), then region 1 (2, 5), then region 2 (0, 4).
  EXPECT_THAT(quad_at, testing::ElementsAre(1, 3, 6, 2, 5, 0, 4));
}

TEST(PackedFile, WithoutCountsAnswersL1Only) {
  std::mt19937 rng(4);
  const atlas::Atlas atlas = test::strip_atlas({0});
  const auto file = temp_file("l1only.pack");
  write_file(file, atlas, test::adversarial_genes(1, 3, rng), {0, 1}, false);
  const PackedFileSource packed(atlas, file);
  Query q;
  q.regions = {"R0"};
  EXPECT_EQ(run_query(packed, q).matches.size(), 3u);
  q.norm = Norm::chi2;
  EXPECT_THROW(run_query(packed, q), Error);
  q.norm = Norm::l1;
  q.level = 3;  // sums cells: needs the counts
  try {
    run_query(packed, q);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr("L1 queries at level 5 only"));
  }
}

TEST(PackedFile, ClearErrors) {
  const atlas::Atlas atlas = test::strip_atlas({0});
  EXPECT_THROW(PackedFileSource(atlas, temp_file("missing.pack")), Error);
  const auto junk = temp_file("junk.pack");
  std::ofstream(junk) << std::string(100, 'x');
  EXPECT_THROW(PackedFileSource(atlas, junk), Error);
  std::mt19937 rng(1);
  const auto good = temp_file("good.pack");
  write_file(good, atlas, test::adversarial_genes(1, 2, rng), {0}, true);
  EXPECT_THROW(PackedFileSource(test::strip_atlas({0, 0}), good), Error);  // atlas mismatch
  {
    const auto twice = temp_file("order_twice.pack");
    const atlas::Atlas two = test::strip_atlas({0, 1});
    write_file(twice, two, test::adversarial_genes(2, 2, rng), {0}, false);
    std::fstream f(twice, std::ios::in | std::ios::out | std::ios::binary);
    std::uint64_t order_offset = 0;
    f.seekg(80);  // the header's storage order offset
    f.read(reinterpret_cast<char*>(&order_offset), sizeof order_offset);
    const std::int32_t quad = 1;
    f.seekp(static_cast<std::streamoff>(order_offset));
    f.write(reinterpret_cast<const char*>(&quad), sizeof quad);  // quad 1 stored twice
    f.close();
    try {
      PackedFileSource(two, twice);
      FAIL();
    } catch (const Error& e) {
      EXPECT_THAT(e.what(), testing::HasSubstr("not a permutation"));
    }
  }
  std::filesystem::resize_file(good, std::filesystem::file_size(good) - 10);
  try {
    PackedFileSource(atlas, good);
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), testing::HasSubstr("truncated"));
  }
  EXPECT_THROW(PackedFileWriter(temp_file("bad.pack"), atlas, {"b", "a"}, {0}, false), Error);
  EXPECT_THROW(PackedFileWriter(temp_file("bad.pack"), atlas, {"a"}, {1, 2}, false), Error);
  PackedFileWriter writer(temp_file("bad.pack"), atlas, {"a"}, {0}, false);
  EXPECT_THROW(writer.write(0, std::vector<QuadCounts>(5)), Error);
  EXPECT_THROW(writer.write(1, std::vector<QuadCounts>(1024)), Error);
}

}  // namespace
}  // namespace geneatlas::query
