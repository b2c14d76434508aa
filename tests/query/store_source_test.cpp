#include "geneatlas/query/store_source.h"

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>

#include "fixtures.h"
#include "geneatlas/core/error.h"
#include "geneatlas/query/packed_from_store.h"
#include "geneatlas/query/query.h"
#include "geneatlas/store/hash.h"

namespace geneatlas::query {
namespace {

namespace fs = std::filesystem;

// Coronal sections are numbered 101..125 beside the sagittal 1..11 (docs/atlas.md): a
// database holding all 36 stores, lists and queries each apart, whatever its number.
TEST(DatabaseSource, ThirtySixSectionsWithNumbersAboveAHundred) {
  const fs::path dir = fs::temp_directory_path() / ("geneatlas_store_sections_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::mt19937 rng(5);
  std::vector<int> numbers;
  for (int n = 1; n <= 11; ++n) numbers.push_back(n);
  for (int n = 101; n <= 125; ++n) numbers.push_back(n);
  std::map<int, std::vector<GeneCounts>> genes;
  std::map<int, atlas::Atlas> atlases;
  {
    store::Database db = store::Database::open(dir / "q.db", store::OpenMode::read_write);
    for (int n : numbers) {
      atlas::Atlas a = test::strip_atlas(std::vector<int>(2 + n % 3, 0));
      a.section = n;
      a.name = "section " + std::to_string(n);
      db.add_section(a);
      atlases.emplace(n, a);
    }
    for (int n : {3, 101, 125}) {
      genes[n] = test::adversarial_genes(atlases.at(n).mesh.num_quads(), 5, rng);
      for (GeneCounts& g : genes[n]) {
        g.name += "_s" + std::to_string(n);
        store::ImageEntry e;
        e.path = g.name + ".png";
        e.sha256 = store::sha256_hex(std::span(reinterpret_cast<const std::uint8_t*>(e.path.data()), e.path.size()));
        e.gene = g.name;
        e.section = n;
        e.status = store::ImageStatus::ok;
        e.counts = store::CountGrid{store::kFineLevel, {}};
        for (const QuadCounts& c : g.finest) e.counts->quads.push_back({c.high, c.medium, c.low, c.none});
        db.add_image(e);
      }
    }
    std::vector<int> listed;
    for (const store::SectionInfo& info : db.sections()) listed.push_back(info.number);
    EXPECT_EQ(listed, numbers);
    EXPECT_EQ(db.section_atlas(125).name, "section 125");
  }
  const DatabaseStore store(dir / "q.db");
  for (int n : {3, 101, 125}) {
    const InMemorySource reference(atlases.at(n), genes[n], {0, 1, 2});
    ASSERT_EQ(store.section(n).num_genes(), 5) << n;
    Query q;
    q.section = n;
    q.painted = {QuadSet{2, {0, 3, 5}}};
    q.target = UniformTarget{Level::high};
    q.top_k = 3;
    const auto got = run_query(store, q).matches;
    const auto want = run_query(reference, q).matches;
    ASSERT_EQ(got.size(), want.size()) << n;
    for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i].gene, want[i].gene) << n;
  }
  EXPECT_EQ(store.section(110).num_genes(), 0);
  fs::remove_all(dir);
}

// The database-backed source answers every query exactly as the in-memory reference does
// on the same counts, for both engines and both norms.
TEST(DatabaseSource, AnswersLikeTheInMemorySource) {
  const fs::path dir = fs::temp_directory_path() / ("geneatlas_store_source_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::mt19937 rng(17);
  atlas::Atlas a = test::strip_atlas({0, 0, 0, 0, 0, 0});  // one region: a valid atlas without inner creases
  a.section = 3;
  std::vector<GeneCounts> genes = test::adversarial_genes(a.mesh.num_quads(), 24, rng);
  {
    store::Database db = store::Database::open(dir / "q.db", store::OpenMode::read_write);
    db.add_section(a);
    for (const GeneCounts& g : genes) {
      store::ImageEntry e;
      e.path = g.name + ".png";
      e.sha256 = store::sha256_hex(std::span(reinterpret_cast<const std::uint8_t*>(e.path.data()), e.path.size()));
      e.gene = g.name;
      e.section = a.section;
      e.status = store::ImageStatus::ok;
      e.counts = store::CountGrid{store::kFineLevel, {}};
      for (const QuadCounts& c : g.finest) e.counts->quads.push_back({c.high, c.medium, c.low, c.none});
      // Every other image arrives with its query summary, as an ingest's workers send it.
      if (db.images().size() % 2 == 1) e.summaries = ingest_summaries(*e.counts, e.path);
      db.add_image(e);
    }
  }
  const InMemorySource reference(a, genes, {0, 1, 2});
  const DatabaseStore store(dir / "q.db");
  const ExpressionSource& source = store.section(a.section);
  ASSERT_EQ(source.num_genes(), reference.num_genes());
  for (int g = 0; g < source.num_genes(); ++g) {
    ASSERT_EQ(source.gene_name(g), reference.gene_name(g));
    const QuadRange range{700, 3000};
    const auto counts = source.finest_counts(g, range);
    const auto expected = reference.finest_counts(g, range);
    for (std::int64_t q = 0; q < range.count; ++q) ASSERT_EQ(counts[q].total(), expected[q].total());
  }
  for (int trial = 0; trial < 60; ++trial) {
    Query q;
    q.section = a.section;
    // Painted regions at random levels, cutting coarse quads.
    QuadSet painted{1 + trial % 4, {}};
    const std::int64_t n = quads_at_level(a.mesh.num_quads(), painted.level);
    for (std::int64_t quad = 0; quad < n; ++quad)
      if (rng() % 3 == 0) painted.quads.push_back(quad);
    if (painted.quads.empty()) painted.quads.push_back(0);
    q.painted = {painted};
    q.norm = trial % 2 ? Norm::chi2 : Norm::l1;
    q.top_k = 1 + trial % 7;
    if (trial % 3 == 0) q.target = GeneTarget{genes[trial % genes.size()].name};
    else q.target = UniformTarget{static_cast<Level>(trial % 4)};
    for (bool exhaustive : {false, true}) {
      q.exhaustive = exhaustive;
      const auto got = run_query(store, q).matches;
      const auto want = run_query(reference, q).matches;
      ASSERT_EQ(got.size(), want.size());
      for (std::size_t i = 0; i < got.size(); ++i) {
        EXPECT_EQ(got[i].gene, want[i].gene) << "trial " << trial;
        EXPECT_DOUBLE_EQ(got[i].error, want[i].error) << "trial " << trial;
      }
    }
  }
  EXPECT_THROW(store.section(99), Error);
  EXPECT_EQ(dynamic_cast<const DatabaseSource&>(source).genes_summarized_at_open(), 12);

  // With the query summaries stored (the rest now), a source opens without reading level 5
  // and answers the same (band sums decoded from the database equal those computed from
  // level 5, for the summaries sent with the images as for those computed afterwards).
  {
    store::Database db = store::Database::open(dir / "q.db", store::OpenMode::read_write);
    EXPECT_EQ(store_query_summaries(db), 12);
    EXPECT_EQ(store_query_summaries(db), 0);
  }
  const DatabaseStore summarized(dir / "q.db");
  const auto& fast = dynamic_cast<const DatabaseSource&>(summarized.section(a.section));
  EXPECT_EQ(fast.genes_summarized_at_open(), 0);
  for (int g = 0; g < fast.num_genes(); ++g)
    for (int level : {0, 1, 2}) {
      const QuadRange all{0, quads_at_level(a.mesh.num_quads(), level)};
      const auto got = fast.band_sums(g, level, all), want = reference.band_sums(g, level, all);
      ASSERT_EQ(std::memcmp(got.data(), want.data(), got.size_bytes()), 0);
    }
  Query q;
  q.section = a.section;
  q.regions = {"r0"};
  q.target = GeneTarget{genes[5].name};
  const auto got = run_query(summarized, q).matches, want = run_query(reference, q).matches;
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i].gene, want[i].gene);

  // Packed from the database, the section answers as the database does, both norms; a
  // change to the section makes the packed file stale, and reading it is then refused.
  {
    store::Database db = store::Database::open(dir / "q.db", store::OpenMode::read_write);
    int progress_calls = 0;
    const PackSummary packed = pack_section(db, a.section, dir / "s3.pack", true, [&](int, int) { ++progress_calls; });
    EXPECT_EQ(packed.genes, 24);
    EXPECT_EQ(progress_calls, 24);
    const auto source = open_packed_section(db, a.section, dir / "s3.pack");
    for (int trial = 0; trial < 20; ++trial) {
      Query p;
      p.section = a.section;
      p.regions = {"r0"};
      p.norm = trial % 2 ? Norm::chi2 : Norm::l1;
      p.top_k = 1 + trial % 5;
      if (trial % 3 == 0) p.target = GeneTarget{genes[trial % genes.size()].name};
      else p.target = UniformTarget{static_cast<Level>(trial % 4)};
      const auto from_pack = run_query(*source, p).matches, from_db = run_query(summarized, p).matches;
      ASSERT_EQ(from_pack.size(), from_db.size());
      for (std::size_t i = 0; i < from_pack.size(); ++i) {
        EXPECT_EQ(from_pack[i].gene, from_db[i].gene) << "trial " << trial;
        EXPECT_DOUBLE_EQ(from_pack[i].error, from_db[i].error) << "trial " << trial;
      }
    }
    const auto refused = [&](int section, const fs::path& file) {
      try {
        open_packed_section(db, section, file);
      } catch (const Error& e) {
        return std::string(e.what());
      }
      return std::string("opened");
    };
    EXPECT_NE(refused(4, dir / "s3.pack").find("holds section 3, not section 4"), std::string::npos);
    fs::copy_file(dir / "s3.pack", dir / "bare.pack");
    EXPECT_NE(refused(a.section, dir / "bare.pack").find("no record"), std::string::npos);
    std::ofstream(dir / "bare.pack.json") << R"({"format": "geneatlas packed section", "section": "3", "section_changes": 1})";
    EXPECT_NE(refused(a.section, dir / "bare.pack").find("not the record of a packed section"), std::string::npos);
    std::ofstream(dir / "bare.pack.json") << "[1, 2";
    EXPECT_NE(refused(a.section, dir / "bare.pack").find("not valid JSON"), std::string::npos);
    db.set_preferred_image(db.images().front().id);  // a change to the section
    EXPECT_NE(refused(a.section, dir / "s3.pack").find("is stale"), std::string::npos);
    EXPECT_THROW(pack_section(db, 99, dir / "s99.pack", false), Error);
  }
  fs::remove_all(dir);
}

TEST(DatabaseSource, QuerySummariesNeedWholeFineCounts) {
  const store::CountGrid level4{4, std::vector<store::CellCounts>(256)};
  EXPECT_THROW(query_summary(level4, "img.png"), Error);
  const store::CountGrid partial{store::kFineLevel, std::vector<store::CellCounts>(1000)};
  EXPECT_THROW(query_summary(partial, "img.png"), Error);
  store::CountGrid too_many{store::kFineLevel, std::vector<store::CellCounts>(1024)};
  too_many.quads[3][0] = 70000;
  try {
    query_summary(too_many, "img.png");
    ADD_FAILURE() << "a count over 16 bits was summarized";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("img.png"), std::string::npos) << e.what();
  }
  // One level-0 quad: the summary holds its band sums at levels 0, 1, 2 (1 + 4 + 16 quads).
  const store::DerivedSummary one = query_summary(store::CountGrid{store::kFineLevel, std::vector<store::CellCounts>(1024)}, "x");
  EXPECT_EQ(one.bytes.size(), 21 * sizeof(BandSums));
  EXPECT_FALSE(one.kind.empty());
}

}  // namespace
}  // namespace geneatlas::query
