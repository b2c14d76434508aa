#include "geneatlas/store/database.h"

#include <sqlite3.h>

#include <cmath>
#include <filesystem>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "store_fakes.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/file_input.h"
#include "geneatlas/store/hash.h"

namespace geneatlas::store {
namespace {

namespace fs = std::filesystem;

class DatabaseTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::fresh_temp_dir("db"); }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path path(const std::string& name) const { return dir_ / name; }

  Database fresh(const std::string& name = "atlas.db") {
    Database db = Database::open(path(name), OpenMode::read_write);
    db.add_section(test::test_section(1));
    db.add_section(test::test_section(2));
    return db;
  }

  static ImageEntry entry(const std::string& gene, int section, unsigned seed, ImageStatus status = ImageStatus::ok,
                          double fit_error = 1.0) {
    ImageEntry e;
    e.path = gene + "_" + std::to_string(seed) + ".png";
    e.sha256 = sha256_hex(std::span(reinterpret_cast<const std::uint8_t*>(e.path.data()), e.path.size()));
    e.gene = gene;
    e.section = section;
    e.status = status;
    if (status == ImageStatus::flagged) e.flags = {"fit residual high"};
    e.fit = {{"seed", seed}};
    e.fit_error = fit_error;
    e.counts = test::fake_counts(test::test_section(section).mesh.num_quads(), seed);
    return e;
  }

  static void raw_exec(const fs::path& file, const std::string& sql) {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    sqlite3_close(db);
  }

  fs::path dir_;
};

TEST_F(DatabaseTest, CreatesReopensAndKeepsSections) {
  { fresh(); }
  const Database db = Database::open(path("atlas.db"), OpenMode::read_only);
  const auto sections = db.sections();
  ASSERT_EQ(sections.size(), 2u);
  EXPECT_EQ(sections[0].number, 1);
  EXPECT_EQ(sections[0].num_level0_quads, 4);
  EXPECT_EQ(sections[0].num_fine_quads(), 4096);
  EXPECT_EQ(sections[1].num_regions, 2);
  const atlas::Atlas a = db.section_atlas(2);
  EXPECT_EQ(atlas::to_json(a), atlas::to_json(test::test_section(2)));
  EXPECT_EQ(db.regions(2).size(), 2u);
  EXPECT_EQ(db.regions(2)[1].acronym, "R1");
  EXPECT_THROW(db.section(7), Error);
  db.check_integrity();
}

TEST_F(DatabaseTest, SameSectionTwiceIsANoOpButADifferentAtlasIsRefused) {
  Database db = fresh();
  db.add_section(test::test_section(1));
  atlas::Atlas other = test::test_section(2);
  other.section = 1;
  EXPECT_THROW(db.add_section(other), Error);
  EXPECT_EQ(db.sections().size(), 2u);
}

// Opening `file` in `mode` throws an Error saying `why`, and leaves the file as it was.
void expect_refused(const fs::path& file, OpenMode mode, const std::string& why) {
  const std::string before = sha256_hex(read_file_bytes(file));
  try {
    Database::open(file, mode);
    ADD_FAILURE() << "opened " << file;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
  }
  EXPECT_EQ(sha256_hex(read_file_bytes(file)), before) << file << " was modified";
}

TEST_F(DatabaseTest, RefusesAFileThatIsNotOursAndLeavesItUnchanged) {
  test::write_text_file(path("notes.txt"), "this is not a database\n");
  expect_refused(path("notes.txt"), OpenMode::read_write, "not a geneatlas database");
  raw_exec(path("other.db"), "CREATE TABLE t(x); INSERT INTO t VALUES (1);");
  expect_refused(path("other.db"), OpenMode::read_write, "not a geneatlas one");
  EXPECT_THROW(Database::open(path("missing.db"), OpenMode::read_only), Error);
}

TEST_F(DatabaseTest, RefusesANewerSchemaWithoutModifyingIt) {
  { fresh(); }
  raw_exec(path("atlas.db"), "PRAGMA wal_checkpoint(TRUNCATE); PRAGMA user_version = 99;");
  expect_refused(path("atlas.db"), OpenMode::read_write, "newer geneatlas");
  expect_refused(path("atlas.db"), OpenMode::read_only, "newer geneatlas");
}

// The writes a section's queries see are counted per section, in the writes' own
// transactions, so that another connection notices them.
TEST_F(DatabaseTest, SectionChangesCountTheWritesOfEachSectionAcrossConnections) {
  Database writer = fresh();
  const Database reader = Database::open(path("atlas.db"), OpenMode::read_only);
  EXPECT_EQ(reader.section_changes(1), 0);
  EXPECT_EQ(reader.section_changes(2), 0);
  const std::int64_t a = writer.add_image(entry("Npy", 2, 11));
  EXPECT_EQ(reader.section_changes(2), 1);
  const std::int64_t b = writer.add_image(entry("Npy", 2, 12, ImageStatus::ok, 2.0));
  EXPECT_EQ(reader.section_changes(2), 2);
  EXPECT_EQ(reader.section_changes(1), 0);  // only the section written to
  writer.update_image_fit(a, {{"corrected", true}}, 0.5, ImageStatus::ok, {}, *entry("Npy", 2, 13).counts);
  EXPECT_EQ(reader.section_changes(2), 3);
  writer.set_preferred_image(b);
  EXPECT_EQ(reader.section_changes(2), 4);
  ImageEntry failed = entry("Gad1", 1, 14, ImageStatus::failed);
  failed.section.reset();
  failed.counts.reset();
  writer.add_image(failed);  // no section: no section changed
  EXPECT_EQ(reader.section_changes(1), 0);
  EXPECT_EQ(reader.section_changes(2), 4);
  EXPECT_THROW(reader.section_changes(7), Error);
}

// A version-1 file (no sections.changes) is read as it is read-only and upgraded in place
// by the first read-write open; its data stay and its counter starts at 0.
TEST_F(DatabaseTest, UpgradesAVersion1File) {
  std::int64_t id = 0;
  {
    Database db = fresh();
    id = db.add_image(entry("Npy", 2, 11));
  }
  raw_exec(path("atlas.db"),
           "ALTER TABLE sections DROP COLUMN changes; ALTER TABLE images DROP COLUMN pixel_size_um; "
           "PRAGMA user_version = 1;");
  const Database old_reader = Database::open(path("atlas.db"), OpenMode::read_only);
  EXPECT_EQ(old_reader.section_changes(2), 0);
  EXPECT_EQ(old_reader.image(id).gene, "Npy");
  EXPECT_EQ(old_reader.image(id).pixel_size_um, image::kDefaultPixelSizeUm);  // what older builds assumed
  EXPECT_THROW(old_reader.section_changes(7), Error);
  {
    Database writer = Database::open(path("atlas.db"), OpenMode::read_write);
    EXPECT_EQ(writer.section_changes(2), 0);
    writer.set_preferred_image(id);
    EXPECT_EQ(writer.section_changes(2), 1);
    EXPECT_EQ(writer.image(id).pixel_size_um, image::kDefaultPixelSizeUm);
    writer.check_integrity();
  }
  // The reader opened before the upgrade sees the counter once the file has one.
  EXPECT_EQ(old_reader.section_changes(2), 1);
  const Database reader = Database::open(path("atlas.db"), OpenMode::read_only);
  EXPECT_EQ(reader.section_changes(2), 1);
  EXPECT_EQ(reader.image_counts(id, 5), *entry("Npy", 2, 11).counts);
  {
    Database writer = Database::open(path("atlas.db"), OpenMode::read_write);
    ImageEntry finer = entry("Npy", 2, 12);
    finer.pixel_size_um = 1.25;
    EXPECT_EQ(writer.image(writer.add_image(finer)).pixel_size_um, 1.25);
  }
  raw_exec(path("atlas.db"), "PRAGMA wal_checkpoint(TRUNCATE); PRAGMA user_version = 0;");
  expect_refused(path("atlas.db"), OpenMode::read_write, "older than any this build reads");
}

TEST_F(DatabaseTest, StoresCountsAtEveryLevelAndReadsRanges) {
  Database db = fresh();
  const ImageEntry e = entry("Npy", 2, 11);
  const std::int64_t id = db.add_image(e);
  for (int level = 0; level <= kFineLevel; ++level) {
    EXPECT_EQ(db.image_counts(id, level), coarsen(*e.counts, level)) << "level " << level;
    EXPECT_GT(db.counts_bytes(id, level), 0u);
  }
  const auto part = db.image_counts_range(id, 5, 1000, 3000);
  ASSERT_EQ(part.size(), 2000u);
  for (std::size_t q = 0; q < part.size(); ++q) ASSERT_EQ(part[q], e.counts->quads[1000 + q]);
  EXPECT_THROW(db.image_counts_range(id, 5, 0, 6145), Error);
  EXPECT_THROW(db.image_counts(id, 6), Error);

  const ImageRecord r = db.image(id);
  EXPECT_EQ(r.pixel_size_um, e.pixel_size_um);
  EXPECT_EQ(r.gene, "Npy");
  EXPECT_EQ(r.section, 2);
  EXPECT_EQ(r.status, ImageStatus::ok);
  EXPECT_EQ(r.fit, e.fit);
  EXPECT_EQ(r.fit_error, e.fit_error);
  EXPECT_FALSE(r.ingested_at.empty());
  EXPECT_EQ(db.image_with_hash(e.sha256), id);
  EXPECT_THROW(db.add_image(e), Error);  // same content hash again
}

TEST_F(DatabaseTest, RejectsInconsistentEntriesWithoutStoringAnything) {
  Database db = fresh();
  ImageEntry wrong_size = entry("Npy", 1, 1);
  wrong_size.counts = test::fake_counts(6, 1);
  EXPECT_THROW(db.add_image(wrong_size), Error);
  ImageEntry no_counts = entry("Npy", 1, 2);
  no_counts.counts.reset();
  EXPECT_THROW(db.add_image(no_counts), Error);
  ImageEntry unknown_section = entry("Npy", 1, 3);
  unknown_section.section = 5;
  EXPECT_THROW(db.add_image(unknown_section), Error);
  ImageEntry nameless_summary = entry("Npy", 1, 5);
  nameless_summary.summaries = {{"", {1, 2}}};
  EXPECT_THAT([&] { db.add_image(nameless_summary); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("a summary without a kind name")));
  ImageEntry failed_with_summary = entry("Npy", 1, 6, ImageStatus::failed);
  failed_with_summary.counts.reset();
  failed_with_summary.summaries = {{"query-bounds", {1}}};
  EXPECT_THAT([&] { db.add_image(failed_with_summary); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("cannot have counts or summaries")));
  for (double pixel_size : {0.0, -3.3, std::nan("")}) {
    ImageEntry bad_pixels = entry("Npy", 1, 4);
    bad_pixels.pixel_size_um = pixel_size;
    EXPECT_THAT([&] { db.add_image(bad_pixels); },
                ::testing::ThrowsMessage<Error>(::testing::HasSubstr("is not a positive number")));
  }
  EXPECT_TRUE(db.images().empty());
  EXPECT_TRUE(db.genes().empty());
}

TEST_F(DatabaseTest, EncodedCountsAreStoredAsThePlainOnesWouldBe) {
  Database plain = fresh("plain.db");
  Database encoded = fresh("encoded.db");
  const ImageEntry e = entry("Npy", 2, 5);
  ImageEntry pre = e;
  pre.encoded_counts = encode_levels(*pre.counts);
  pre.counts.reset();
  const std::int64_t a = plain.add_image(e);
  const std::int64_t b = encoded.add_image(pre);
  for (int level = 0; level <= kFineLevel; ++level) {
    EXPECT_EQ(encoded.counts_blob(b, level), plain.counts_blob(a, level)) << level;
    EXPECT_EQ(encoded.image_counts(b, level), coarsen(*e.counts, level)) << level;
  }
  encoded.check_integrity();
}

TEST_F(DatabaseTest, ABatchIsStoredInOneTransactionOrNotAtAll) {
  Database db = fresh();
  std::vector<ImageEntry> batch = {entry("A", 1, 1), entry("B", 2, 2), entry("C", 1, 3)};
  batch[1].encoded_counts = encode_levels(*batch[1].counts);
  batch[1].counts.reset();
  const std::int64_t changes = db.section_changes(1);
  const std::vector<std::int64_t> ids = db.add_images(batch);
  ASSERT_EQ(ids.size(), 3u);
  EXPECT_EQ(db.image(ids[1]).gene, "B");
  EXPECT_EQ(db.image_counts(ids[2], 5), *batch[2].counts);
  EXPECT_EQ(db.section_changes(1), changes + 2);

  // One bad entry refuses the whole batch: a repeated hash, or counts of the wrong section.
  std::vector<ImageEntry> repeated = {entry("D", 1, 4), entry("D", 1, 4)};
  EXPECT_THROW(db.add_images(repeated), Error);
  std::vector<ImageEntry> wrong = {entry("E", 1, 5), entry("F", 1, 6)};
  wrong[1].encoded_counts = encode_levels(test::fake_counts(test::test_section(2).mesh.num_quads(), 6));
  wrong[1].counts.reset();
  EXPECT_THROW(db.add_images(wrong), Error);
  wrong[1].encoded_counts->levels.pop_back();
  EXPECT_THROW(db.add_images(wrong), Error);
  EXPECT_EQ(db.images().size(), 3u);
  db.check_integrity();
}

TEST_F(DatabaseTest, GenesByNameAliasAndPrefix) {
  Database db = fresh();
  const GeneId npy = db.add_gene("Npy");
  EXPECT_EQ(db.add_gene("NPY"), npy);  // names are case-insensitive
  db.add_gene_alias(npy, "neuropeptide Y");
  db.add_gene("Neurod6");
  db.add_gene("Epha4");
  db.add_gene("N_odd");
  EXPECT_EQ(db.find_gene("npy")->id, npy);
  EXPECT_EQ(db.find_gene("Neuropeptide y")->name, "Npy");
  EXPECT_FALSE(db.find_gene("Gad1"));
  std::vector<std::string> names;
  for (const auto& g : db.genes_with_prefix("ne", 10)) names.push_back(g.name);
  EXPECT_EQ(names, std::vector<std::string>({"Neurod6"}));
  EXPECT_EQ(db.genes_with_prefix("N_", 10).size(), 1u);  // '_' is not a wildcard
  EXPECT_EQ(db.genes_with_prefix("", 2).size(), 2u);
  EXPECT_EQ(db.genes().front().name, "Epha4");
  EXPECT_EQ(db.find_gene("Npy")->aliases, std::vector<std::string>({"neuropeptide Y"}));
}

TEST_F(DatabaseTest, ChoosesBestFittingUnflaggedImageAndSaysWhich) {
  Database db = fresh();
  const auto worse = db.add_image(entry("Npy", 1, 1, ImageStatus::ok, 3.0));
  const auto best = db.add_image(entry("Npy", 1, 2, ImageStatus::ok, 2.0));
  const auto flagged = db.add_image(entry("Npy", 1, 3, ImageStatus::flagged, 0.5));
  const auto only_flagged = db.add_image(entry("Gad1", 1, 4, ImageStatus::flagged, 1.0));
  db.add_image(entry("Npy", 2, 5));
  const GeneId npy = db.find_gene("Npy")->id;
  const GeneId gad1 = db.find_gene("Gad1")->id;

  auto choice = db.chosen_image(npy, 1);
  ASSERT_TRUE(choice);
  EXPECT_EQ(choice->image_id, best);
  EXPECT_EQ(choice->candidates, 2);
  EXPECT_EQ(db.chosen_image(npy, 1, ImagePolicy::allow_flagged)->image_id, best);  // unflagged first
  EXPECT_FALSE(db.chosen_image(gad1, 1));
  EXPECT_EQ(db.chosen_image(gad1, 1, ImagePolicy::allow_flagged)->image_id, only_flagged);
  EXPECT_EQ(db.gene_counts("npy", 1, 5), db.image_counts(best, 5));
  EXPECT_THROW(db.gene_counts("Gad1", 1, 5), Error);

  const auto listed = db.expressions(1);
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed[0].gene_name, "Npy");
  EXPECT_EQ(listed[0].image_id, best);
  const auto all = db.expressions(1, ImagePolicy::allow_flagged);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].gene_name, "Gad1");
  EXPECT_EQ(all[0].status, ImageStatus::flagged);

  db.set_preferred_image(flagged);  // a person's choice wins, flagged or not
  EXPECT_EQ(db.chosen_image(npy, 1)->image_id, flagged);
  EXPECT_TRUE(db.chosen_image(npy, 1)->preferred);
  db.set_preferred_image(worse);
  EXPECT_EQ(db.chosen_image(npy, 1)->image_id, worse);
  EXPECT_EQ(db.images(npy, 1).size(), 3u);
  EXPECT_EQ(db.status_counts().at(ImageStatus::flagged), 2);
}

TEST_F(DatabaseTest, FailedImagesAreKeptWithTheirReason) {
  Database db = fresh();
  ImageEntry failed;
  failed.path = "broken.png";
  failed.sha256 = "abc";
  failed.gene = "Npy";
  failed.error = "not a PNG file";
  const auto id = db.add_image(failed);
  EXPECT_EQ(db.image(id).error, "not a PNG file");
  EXPECT_EQ(db.image(id).status, ImageStatus::failed);
  EXPECT_THROW(db.image_counts(id, 0), Error);
  EXPECT_FALSE(db.chosen_image(db.find_gene("Npy")->id, 1, ImagePolicy::allow_flagged));
}

TEST_F(DatabaseTest, SummariesSentWithAnImageAreStoredWithIt) {
  Database db = fresh();
  ImageEntry e = entry("Npy", 1, 1);
  e.summaries = {{"query-bounds", {1, 2, 3}}, {"other", {}}};
  ImageEntry duplicate = entry("Gad1", 1, 2);
  duplicate.sha256 = e.sha256;
  duplicate.summaries = {{"query-bounds", {9}}};
  // A batch refused as a whole stores neither image's summaries.
  EXPECT_THROW(db.add_images(std::vector<ImageEntry>{e, duplicate}), Error);
  EXPECT_TRUE(db.images().empty());
  const auto id = db.add_image(e);
  EXPECT_EQ(db.summary(id, "query-bounds"), std::vector<std::uint8_t>({1, 2, 3}));
  EXPECT_EQ(db.summary(id, "other"), std::vector<std::uint8_t>());
  EXPECT_FALSE(db.summary(id, "unknown"));
  db.check_integrity();
}

TEST_F(DatabaseTest, UpdatedFitReplacesCountsAndDropsSummaries) {
  Database db = fresh();
  const auto id = db.add_image(entry("Npy", 1, 1, ImageStatus::flagged));
  db.put_summary(id, "query-bounds", std::vector<std::uint8_t>{1, 2, 3});
  EXPECT_EQ(db.summary(id, "query-bounds"), std::vector<std::uint8_t>({1, 2, 3}));
  const CountGrid corrected = test::fake_counts(4, 77);
  db.update_image_fit(id, {{"corrected", true}}, 0.1, ImageStatus::ok, {}, corrected);
  EXPECT_EQ(db.image_counts(id, 5), corrected);
  EXPECT_EQ(db.image_counts(id, 1), coarsen(corrected, 1));
  EXPECT_EQ(db.image(id).status, ImageStatus::ok);
  EXPECT_FALSE(db.summary(id, "query-bounds"));
  db.check_integrity();
}

TEST_F(DatabaseTest, ReadOnlyRefusesWrites) {
  { fresh(); }
  Database db = Database::open(path("atlas.db"), OpenMode::read_only);
  EXPECT_TRUE(db.read_only());
  EXPECT_THROW(db.add_gene("Npy"), Error);
  EXPECT_THROW(db.add_image(entry("Npy", 1, 1)), Error);
}

TEST_F(DatabaseTest, ReadersSeeCommittedImagesWhileAWriterWorks) {
  Database writer = fresh();
  writer.add_image(entry("Npy", 1, 1));
  Database reader = Database::open(path("atlas.db"), OpenMode::read_only);
  std::thread writing([&] {
    for (unsigned seed = 2; seed < 12; ++seed) writer.add_image(entry("Gene" + std::to_string(seed), 1, seed));
  });
  // Reads never block on the writer (WAL): each sees a consistent, growing set.
  std::size_t seen = 0;
  for (int i = 0; i < 50; ++i) {
    const auto listed = reader.expressions(1);
    EXPECT_GE(listed.size(), seen);
    seen = listed.size();
    for (const auto& r : listed) ASSERT_EQ(reader.image_counts(r.image_id, 0).num_quads(), 4);
  }
  writing.join();
  EXPECT_EQ(reader.expressions(1).size(), 11u);
}

}  // namespace
}  // namespace geneatlas::store
