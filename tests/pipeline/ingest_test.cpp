#include "geneatlas/pipeline/ingest.h"

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "fake_processor.h"
#include "geneatlas/core/error.h"

namespace geneatlas::pipeline {
namespace {

using namespace store;

namespace fs = std::filesystem;

class IngestTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::fresh_temp_dir("ingest"); }
  void TearDown() override { fs::remove_all(dir_); }

  Database fresh() {
    Database db = Database::open(dir_ / "atlas.db", OpenMode::read_write);
    db.add_section(test::test_section(1));
    db.add_section(test::test_section(2));
    return db;
  }
  fs::path image(const std::string& name, const std::string& content) {
    test::write_text_file(dir_ / name, content);
    return dir_ / name;
  }
  static ImageProcessor processor() { return test::fake_processor({{1, 4}, {2, 6}}); }

  fs::path dir_;
};

TEST_F(IngestTest, GeneFromFileName) {
  EXPECT_EQ(gene_from_file_name("/a/b/Npy_s06_2.png"), "Npy");
  EXPECT_EQ(gene_from_file_name("Gad1.tif"), "Gad1");
  EXPECT_EQ(gene_from_file_name("H2-K1_x.png"), "H2-K1");
  EXPECT_THROW(gene_from_file_name("_s06.png"), Error);
}

TEST_F(IngestTest, ReadsManifestsAndReportsTheirMistakes) {
  const auto manifest = image("m.csv",
                              "gene,file,section\n"
                              "Npy,a.png,1\n"
                              "\"Gad, 1\",\"sub dir/b.png\",\n"
                              ",Epha4_3.png,2\n");
  const auto jobs = read_manifest(manifest);
  ASSERT_EQ(jobs.size(), 3u);
  EXPECT_EQ(jobs[0].file, dir_ / "a.png");
  EXPECT_EQ(jobs[0].section, 1);
  EXPECT_EQ(jobs[1].gene, "Gad, 1");
  EXPECT_EQ(jobs[1].file, dir_ / "sub dir/b.png");
  EXPECT_FALSE(jobs[1].section);
  EXPECT_EQ(jobs[2].gene, "Epha4");
  for (const IngestJob& job : jobs) EXPECT_EQ(job.pixel_size_um, image::kDefaultPixelSizeUm);

  // An optional pixel_size_um column; an empty field takes the default given.
  const auto sized = read_manifest(image("sized.csv",
                                         "file,gene,section,pixel_size_um\n"
                                         "a.png,Npy,1,1.07\n"
                                         "b.png,Gad1,1,\n"),
                                   2.5);
  ASSERT_EQ(sized.size(), 2u);
  EXPECT_EQ(sized[0].pixel_size_um, 1.07);
  EXPECT_EQ(sized[1].pixel_size_um, 2.5);
  EXPECT_EQ(jobs_from_files({dir_ / "Npy_1.png"}, 1, 0.5).front().pixel_size_um, 0.5);

  auto message = [&](const std::string& text) {
    try {
      read_manifest(image("bad.csv", text));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("file,gene\na.png,Npy\n").find("missing 'section'"), std::string::npos);
  EXPECT_NE(message("file,gene,section\na.png,Npy,six\n").find("bad.csv:2"), std::string::npos);
  EXPECT_NE(message("file,gene,section\na.png,Npy\n").find("2 fields"), std::string::npos);
  for (const char* bad : {"0", "-1", "3.3um", "nan", "inf", "1e308", "1e6", "1e-300", "0.19", "50.1"})
    EXPECT_NE(message(std::string("file,gene,section,pixel_size_um\na.png,Npy,1,") + bad + "\n")
                  .find(std::string("bad.csv:2: pixel size '") + bad + "' is not a number of micrometres in [0.2, 50]"),
              std::string::npos)
        << bad;
  // A spreadsheet's byte order mark before the header; a column named twice.
  EXPECT_EQ(read_manifest(image("bom.csv", "\xEF\xBB\xBF" "file,gene,section\na.png,Npy,1\n")).size(), 1u);
  EXPECT_NE(message("file,gene,section,file\na.png,Npy,1,b.png\n").find("bad.csv:1: the header names the column 'file' twice"),
            std::string::npos);
  // Gene names must be UTF-8 (the server's JSON carries them): bytes FF FE are refused.
  EXPECT_NE(message("file,gene,section\na.png,\xFF\xFE,1\n").find("bad.csv:2: the gene name is not valid UTF-8"),
            std::string::npos);
  EXPECT_NE(message("file,gene,section\n\xFF\xFE.png,,1\n").find("is not valid UTF-8"), std::string::npos);
  EXPECT_EQ(read_manifest(image("utf8.csv", "file,gene,section\na.png,Gène\u2013x,1\n")).front().gene, "Gène\u2013x");
  EXPECT_THROW(read_manifest(dir_ / "absent.csv"), Error);
}

TEST_F(IngestTest, RefusesUnknownSectionsAndDuplicatesBeforeProcessing) {
  Database db = fresh();
  const auto a = image("Npy_1.png", "FAKE 1 1");
  EXPECT_THROW(ingest(db, {{a, "Npy", 1}, {a, "Npy", 2}}, processor(), {1, nullptr}), Error);
  try {
    ingest(db, {{a, "Npy", 1}, {image("Gad1.png", "FAKE 1 2"), "Gad1", 9}}, processor(), {1, nullptr});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown section 9"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(db.images().empty());
}

TEST_F(IngestTest, StoresEveryOutcomeAndResumesByContentHash) {
  Database db = fresh();
  std::vector<fs::path> files = {
      image("Npy_a.png", "FAKE 1 1"),         image("Npy_b.png", "FLAG 1 2 faint staining"),
      image("Gad1_a.png", "FAKE 2 3"),        image("Broken_a.png", "\x89PNG garbage"),
      image("Blank_a.png", "NOTBRAIN"),       image("Copy_a.png", "FAKE 1 1"),  // same bytes as Npy_a
  };
  files.push_back(dir_ / "Missing_a.png");
  const auto jobs = jobs_from_files(files, std::nullopt, 2.0);
  const IngestSummary first = ingest(db, jobs, processor(), {2, nullptr});
  EXPECT_EQ(first.jobs, 7);
  EXPECT_EQ(first.skipped, 1);  // the copy
  EXPECT_EQ(first.stored.at(ImageStatus::ok), 2);
  EXPECT_EQ(first.stored.at(ImageStatus::flagged), 1);
  EXPECT_EQ(first.stored.at(ImageStatus::failed), 3);
  EXPECT_EQ(first.problems.size(), 4u);

  const auto stored = db.images();
  ASSERT_EQ(stored.size(), 6u);
  for (const ImageRecord& r : stored) {
    if (r.gene == "Broken") {
      EXPECT_NE(r.error.find("damaged"), std::string::npos);
    } else if (r.gene == "Blank") {
      EXPECT_EQ(r.error, "no brain tissue found");
    } else if (r.gene == "Missing") {
      EXPECT_NE(r.error.find("cannot open"), std::string::npos);
    } else if (r.status == ImageStatus::flagged) {
      EXPECT_EQ(r.flags, std::vector<std::string>({"faint staining"}));
    }
    EXPECT_TRUE(r.timings.contains("total"));
    EXPECT_EQ(r.pixel_size_um, 2.0) << r.path;  // every outcome keeps its job's pixel size
  }
  const GeneId gad1 = db.find_gene("Gad1")->id;
  EXPECT_EQ(db.image_counts(db.chosen_image(gad1, 2)->image_id, 5), test::fake_counts(6, 3));

  const IngestSummary again = ingest(db, jobs, processor(), {2, nullptr});
  EXPECT_EQ(again.skipped, 7);
  EXPECT_EQ(again.processed(), 0);
  EXPECT_EQ(db.images().size(), 6u);

  const std::string text = format_summary(first, db.status_counts());
  EXPECT_NE(text.find("2 ok, 1 flagged, 3 failed, 1 already stored"), std::string::npos) << text;
  EXPECT_NE(text.find("faint staining"), std::string::npos) << text;
}

// Issue 19: a folder given as an image aborted the whole ingest (an uncaught
// std::ios_base::failure in a worker); it is now one failed image among the others.
TEST_F(IngestTest, AFolderOrAFifoIsAFailedImageNotACrash) {
  Database db = fresh();
  fs::create_directories(dir_ / "Npy_folder");
  ASSERT_EQ(::mkfifo((dir_ / "Gad1_fifo.png").c_str(), 0600), 0);
  const auto jobs = jobs_from_files({dir_ / "Npy_folder", dir_ / "Gad1_fifo.png", image("Calb1_a.png", "FAKE 1 1")}, 1);
  const IngestSummary summary = ingest(db, jobs, processor(), {2, nullptr});
  EXPECT_EQ(summary.stored.at(ImageStatus::failed), 2);
  EXPECT_EQ(summary.stored.at(ImageStatus::ok), 1);
  for (const ImageRecord& r : db.images()) {
    if (r.gene == "Npy") EXPECT_NE(r.error.find("is a folder, not a file"), std::string::npos) << r.error;
    if (r.gene == "Gad1") EXPECT_NE(r.error.find("is not a regular file"), std::string::npos) << r.error;
  }
  // Their gene rows stay (an image needs one) but gene lists for the page name only genes
  // with a counted image.
  std::vector<std::string> listed;
  for (const GeneInfo& g : db.genes_with_prefix("", 10, Database::GeneListing::with_counted_images)) listed.push_back(g.name);
  EXPECT_EQ(listed, std::vector<std::string>({"Calb1"}));
  EXPECT_EQ(db.genes_with_prefix("", 10).size(), 3u);
}

TEST_F(IngestTest, RefusesPixelSizesOutOfRangeAndBadGeneNamesBeforeProcessing) {
  Database db = fresh();
  const auto a = image("Npy_1.png", "FAKE 1 1");
  for (double bad : {1e308, 1e6, 1e-300, 0.0}) {
    EXPECT_THAT([&] { ingest(db, {{a, "Npy", 1, bad}}, processor(), {1, nullptr}); },
                ::testing::ThrowsMessage<Error>(::testing::HasSubstr("µm is outside [0.2, 50] µm")))
        << bad;
  }
  EXPECT_THAT([&] { ingest(db, {{a, "\xFF\xFE", 1}}, processor(), {1, nullptr}); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("the gene name is not valid UTF-8")));
  EXPECT_TRUE(db.images().empty());
}

TEST_F(IngestTest, ManyImagesOnTwoWorkersAllArriveOnce) {
  Database db = fresh();
  std::vector<fs::path> files;
  for (int i = 0; i < 40; ++i) files.push_back(image("G" + std::to_string(i) + "_x.png", "FAKE 1 " + std::to_string(100 + i)));
  const IngestSummary s = ingest(db, jobs_from_files(files, 1), processor(), {2, nullptr});
  EXPECT_EQ(s.stored.at(ImageStatus::ok), 40);
  EXPECT_EQ(db.expressions(1).size(), 40u);
  for (const auto& r : db.expressions(1)) {
    const int i = std::stoi(r.gene_name.substr(1));
    ASSERT_EQ(db.image_counts(r.image_id, 5), test::fake_counts(4, 100 + i)) << r.gene_name;
  }
  db.check_integrity();
}

}  // namespace
}  // namespace geneatlas::pipeline
