#include "geneatlas/pipeline/cluster_messages.h"

#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "store/store_fakes.h"

namespace geneatlas::pipeline {
namespace {

using namespace store;

TEST(ClusterMessagesTest, AJobArrivesWithItsFileBytesAndHash) {
  const JobMessage sent{7, {"/data/Npy_s06.png", "Npy", 6, 2.5}, "ab12", {0, 255, 17, 0, 3}};
  const JobMessage got = unpack_job(pack_job(sent));
  EXPECT_EQ(got.index, 7u);
  EXPECT_EQ(got.job.file, sent.job.file);
  EXPECT_EQ(got.job.gene, "Npy");
  EXPECT_EQ(got.job.section, 6);
  EXPECT_EQ(got.job.pixel_size_um, 2.5);
  EXPECT_EQ(got.sha256, "ab12");
  EXPECT_EQ(got.bytes, sent.bytes);
  const JobMessage find_section = unpack_job(pack_job({0, {"a.png", "A", std::nullopt}, "h", {}}));
  EXPECT_FALSE(find_section.job.section);
  EXPECT_TRUE(find_section.bytes.empty());
}

TEST(ClusterMessagesTest, AResultArrivesBitForBitWithItsEncodedCounts) {
  ResultMessage sent{3, {}};
  ImageEntry& e = sent.entry;
  e.path = "/data/G1_x.png";
  e.sha256 = "ff00";
  e.gene = "G1";
  e.section = 1;
  e.status = ImageStatus::flagged;
  e.flags = {"faint stain", "fit: error 9.1% is above 8.0%"};
  e.fit = {{"vertices", {{0.1, 1.0 / 3.0}, {2.0, 1e-300}}}, {"error", 0.0912345678901234}, {"iterations", 12}};
  e.fit_error = 0.0912345678901234;
  e.timings = {{"fit", 1.25}};
  e.width = 4200;
  e.height = 2894;
  e.pixel_size_um = 3.3;
  e.encoded_counts = encode_levels(test::fake_counts(4, 9));
  e.summaries = {{"query.band_sums", {7, 0, 255}}, {"empty", {}}};
  const ResultMessage got = unpack_result(pack_result(sent));
  EXPECT_EQ(got.index, 3u);
  EXPECT_EQ(got.entry.path, e.path);
  EXPECT_EQ(got.entry.sha256, e.sha256);
  EXPECT_EQ(got.entry.gene, e.gene);
  EXPECT_EQ(got.entry.section, e.section);
  EXPECT_EQ(got.entry.status, e.status);
  EXPECT_EQ(got.entry.flags, e.flags);
  EXPECT_EQ(got.entry.fit.dump(), e.fit.dump());
  EXPECT_EQ(got.entry.fit["vertices"][0][1].get<double>(), 1.0 / 3.0);
  EXPECT_EQ(got.entry.fit_error, e.fit_error);
  EXPECT_EQ(got.entry.timings, e.timings);
  EXPECT_EQ(got.entry.width, 4200);
  EXPECT_EQ(got.entry.height, 2894);
  EXPECT_EQ(got.entry.pixel_size_um, 3.3);
  ASSERT_TRUE(got.entry.encoded_counts);
  EXPECT_EQ(*got.entry.encoded_counts, *e.encoded_counts);
  EXPECT_FALSE(got.entry.counts);
  ASSERT_EQ(got.entry.summaries.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(got.entry.summaries[i].kind, e.summaries[i].kind);
    EXPECT_EQ(got.entry.summaries[i].bytes, e.summaries[i].bytes);
  }
}

TEST(ClusterMessagesTest, AFailedResultHasNoCounts) {
  ResultMessage sent{0, {}};
  sent.entry.path = "x.png";
  sent.entry.sha256 = "unreadable:x.png";
  sent.entry.error = "cannot read";
  const ResultMessage got = unpack_result(pack_result(sent));
  EXPECT_EQ(got.entry.status, ImageStatus::failed);
  EXPECT_EQ(got.entry.error, "cannot read");
  EXPECT_FALSE(got.entry.fit_error);
  EXPECT_FALSE(got.entry.section);
  EXPECT_FALSE(got.entry.encoded_counts);
}

TEST(ClusterMessagesTest, PlainCountsAreRefusedAtPacking) {
  ResultMessage sent{0, {}};
  sent.entry.path = "x.png";
  sent.entry.counts = test::fake_counts(4, 1);
  EXPECT_THROW(pack_result(sent), Error);
}

TEST(ClusterMessagesTest, SectionsArriveAsTheirAtlases) {
  const std::vector<atlas::Atlas> sent = {test::test_section(1), test::test_section(2)};
  const auto got = unpack_sections(pack_sections(sent));
  ASSERT_EQ(got.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) EXPECT_EQ(atlas::to_json(got[i]), atlas::to_json(sent[i]));
}

TEST(ClusterMessagesTest, DamagedMessagesAreRefusedWithAReason) {
  ResultMessage sent{0, {}};
  sent.entry.path = "x.png";
  sent.entry.sha256 = "h";
  sent.entry.status = ImageStatus::ok;
  sent.entry.section = 1;
  sent.entry.encoded_counts = encode_levels(test::fake_counts(4, 2));
  sent.entry.summaries = {{"query.band_sums", std::vector<std::uint8_t>(40, 3)}};
  const std::vector<std::uint8_t> good = pack_result(sent);
  const auto refuses = [](std::vector<std::uint8_t> bytes, const std::string& reason) {
    try {
      unpack_result(bytes);
      ADD_FAILURE() << "accepted a message with " << reason;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("ingest message: "), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(reason), std::string::npos) << e.what();
    }
  };
  refuses({1, 0}, "truncated");
  refuses({std::vector<std::uint8_t>(good.begin(), good.end() - 10)}, "the summaries are truncated");
  refuses({std::vector<std::uint8_t>(good.begin(), good.end() - 50)}, "the count blobs are truncated");
  std::vector<std::uint8_t> longer = good;
  longer.push_back(0);
  refuses(longer, "bytes after the count blobs and summaries");
  std::vector<std::uint8_t> not_cbor = good;
  not_cbor[4] = 0xff;
  refuses(not_cbor, "not valid CBOR");
  EXPECT_THROW(unpack_job(std::vector<std::uint8_t>{9, 0, 0, 0, 1}), Error);
  EXPECT_THROW(unpack_sections(std::vector<std::uint8_t>{}), Error);
}

}  // namespace
}  // namespace geneatlas::pipeline
