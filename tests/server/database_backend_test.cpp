// The server over a real expression database: the store's read API and the query engine
// behind the same HTTP answers the in-memory test backend gives (fake_backend.h).
#include "geneatlas/server/database_backend.h"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <opencv2/imgcodecs.hpp>
#include <sqlite3.h>

#include "geneatlas/core/error.h"
#include "geneatlas/server/http_error.h"
#include "geneatlas/server/http_server.h"
#include "server/fake_backend.h"
#include "server/test_atlas.h"

namespace geneatlas::server {
namespace {

using nlohmann::json;

// Stores one image of `gene` at section 6 with the test fit and 4 cells a level-5 quad.
void add_test_image(store::Database& db, const std::filesystem::path& folder, const test::TestGene& gene, int index) {
  const Positions fit = viz::to_pixels(test::server_test_atlases()[0].mesh.vertices, test::test_atlas_to_pixels());
  json vertices = json::array();
  for (Eigen::Index i = 0; i < fit.rows(); ++i) vertices.push_back({fit(i, 0), fit(i, 1)});
  store::ImageEntry e;
  e.path = (folder / fmt::format("{}_s06.png", gene.name)).string();
  cv::imwrite(e.path, test::test_image_pixels());
  e.sha256 = fmt::format("{:064x}", index);
  e.gene = gene.name;
  e.section = 6;
  e.status = gene.name == "Zic1" ? store::ImageStatus::flagged : store::ImageStatus::ok;
  if (gene.name == "Zic1") e.flags = {"fit error 0.11 above 0.08"};
  e.fit = {{"vertices", vertices}};
  e.fit_error = 0.03;
  e.width = e.height = test::kTestImageSize;
  e.pixel_size_um = 1.5;
  store::CountGrid counts{5, {}};
  for (std::uint8_t level : gene.level5) {
    store::CellCounts c{};
    c[3 - level] = test::kTestCellsPerQuad;  // store order: high, medium, low, none
    counts.quads.push_back(c);
  }
  e.counts = std::move(counts);
  db.add_image(e);
}

// A database with the test genes at section 6, one image each (Zic1's flagged).
std::filesystem::path make_database(const std::filesystem::path& folder) {
  std::filesystem::create_directories(folder);
  const auto file = folder / "test.db";
  std::filesystem::remove(file);
  auto db = store::Database::open(file, store::OpenMode::read_write);
  db.add_section(test::server_test_atlases()[0]);
  int index = 0;
  for (const test::TestGene& gene : test::test_genes()) add_test_image(db, folder, gene, ++index);
  return file;
}

class DatabaseServer : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    file_ = make_database(std::filesystem::temp_directory_path() / fmt::format("geneatlas_server_db_{}", ::getpid()));
  }
  void SetUp() override {
    OpenedDatabase data = open_database(file_);
    ServerOptions options;
    options.port = 0;
    server_ = std::make_unique<Server>(std::move(data.sections), options, data.backend);
    port_ = server_->bind();
    thread_ = std::thread([this] { server_->run(); });
  }
  void TearDown() override {
    server_->stop();
    thread_.join();
  }
  json get(const std::string& path) {
    httplib::Client c("127.0.0.1", port_);
    const auto r = c.Get(path);
    EXPECT_TRUE(r && r->status == 200) << path << ": " << (r ? r->body : "no response");
    return r && r->status == 200 ? json::parse(r->body) : json();
  }
  json query(const json& body) {
    httplib::Client c("127.0.0.1", port_);
    const auto r = c.Post("/api/query", body.dump(), "application/json");
    EXPECT_TRUE(r && r->status == 200) << (r ? r->body : "no response");
    return r && r->status == 200 ? json::parse(r->body) : json();
  }

  static inline std::filesystem::path file_;
  std::unique_ptr<Server> server_;
  std::thread thread_;
  int port_ = 0;
};

TEST_F(DatabaseServer, SectionsGenesAndExpressionComeFromTheDatabase) {
  const json sections = get("/api/sections");
  ASSERT_EQ(sections.size(), 1u);
  EXPECT_EQ(sections[0]["section"], 6);
  const json genes = get("/api/genes?prefix=n");
  ASSERT_EQ(genes.size(), 2u);
  EXPECT_EQ(genes[0]["name"], "Neurod6");
  EXPECT_EQ(genes[0]["sections"], json({6}));
  const json map = get("/api/genes/npy/expression?section=6&level=0");
  ASSERT_EQ(map["average"].size(), 64u);
  EXPECT_DOUBLE_EQ(map["average"][4].get<double>(), 3.0);
  EXPECT_DOUBLE_EQ(map["average"][5].get<double>(), 1.5);
  EXPECT_DOUBLE_EQ(map["average"][13].get<double>(), 0.75);
  EXPECT_EQ(map["cells"][0], 4 * 1024);
}

TEST_F(DatabaseServer, ImagesFitsAndOverlay) {
  const json images = get("/api/images?gene=Zic1");
  ASSERT_EQ(images.size(), 1u);
  EXPECT_EQ(images[0]["status"], "flagged");
  EXPECT_EQ(images[0]["used"], false);  // queries use unflagged images only
  EXPECT_EQ(images[0]["cells"], 4 * 65536);
  EXPECT_EQ(images[0]["pixel_size_um"], 1.5);
  const int id = images[0]["id"];
  EXPECT_EQ(get(fmt::format("/api/images/{}/fit", id))["control_points"].size(), 162u);
  httplib::Client c("127.0.0.1", port_);
  const auto png = c.Get(fmt::format("/api/images/{}/overlay.png", id));
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(c.Get("/api/images/999")->status, 404);
}

// Figures 12 and 13 through the real query engine, multi-resolution and exhaustive.
TEST_F(DatabaseServer, PaperQueries) {
  for (const bool exhaustive : {false, true}) {
    const json hot_spot = query({{"section", 6}, {"regions", {"Thalamus"}}, {"target", "high"},
                                 {"region_paint", {{"level", 1}, {"quads", {16}}}}, {"exhaustive", exhaustive}});
    // Level-1 quad 16 is the lower-left quarter of level-0 quad 4 (x 4..4.5, y 0..0.5): Npy
    // and Gad1 are high there, tied at 0, ordered by name.
    ASSERT_GE(hot_spot["results"].size(), 2u);
    EXPECT_EQ(hot_spot["results"][0]["gene"], "Gad1");
    EXPECT_EQ(hot_spot["results"][1]["gene"], "Npy");
    EXPECT_EQ(hot_spot["results"][1]["error"], 0.0);
    const json similar = query({{"section", 6}, {"regions", {"Isocortex"}}, {"target", {{"gene", "NEUROD6"}}}, {"exhaustive", exhaustive}});
    ASSERT_FALSE(similar["results"].empty());
    // The same ranking and errors as the brute-force test backend (http_server_test.cpp).
    EXPECT_EQ(similar["results"][0]["gene"], "Epha4") << "exhaustive " << exhaustive;
    EXPECT_EQ(similar["results"][0]["error"], 2.0 * 2048);
    EXPECT_EQ(similar["results"][1]["gene"], "Calb1");
    EXPECT_EQ(similar["results"][1]["error"], 8192.0 + 24576.0);
    for (const json& m : similar["results"]) {
      EXPECT_NE(m["gene"], "Neurod6");
      EXPECT_NE(m["gene"], "Zic1");  // flagged: not used for queries
    }
  }
}

// Readers are answered while another connection holds the database's write lock (as an
// ingest does while it stores an image), and while images are added one after another;
// the next query sees the new gene.
TEST_F(DatabaseServer, ReadersWhileAnIngestWrites) {
  std::mutex mutex;
  std::condition_variable changed;
  bool locked = false, readers_done = false;
  std::atomic<int> ok{0};
  std::thread writer([&] {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(file_.c_str(), &raw), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw, "BEGIN IMMEDIATE; INSERT INTO meta(key, value) VALUES ('writer', 'busy')", nullptr,
                           nullptr, nullptr),
              SQLITE_OK);
    {
      std::unique_lock lock(mutex);
      locked = true;
      changed.notify_all();
      changed.wait(lock, [&] { return readers_done; });
    }
    EXPECT_EQ(sqlite3_exec(raw, "ROLLBACK", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(raw);
    auto db = store::Database::open(file_, store::OpenMode::read_write);
    const auto genes = test::test_genes();
    test::TestGene copy = *std::find_if(genes.begin(), genes.end(), [](const auto& g) { return g.name == "Npy"; });
    for (int i = 0; i < 5; ++i) {
      copy.name = fmt::format("Zz{}", i + 1);  // Npy's pattern under names that sort last
      add_test_image(db, file_.parent_path(), copy, 1000 + i);
    }
  });
  const auto read = [&](int rounds) {
    httplib::Client c("127.0.0.1", port_);
    for (int i = 0; i < rounds; ++i) {
      const auto map = c.Get("/api/genes/Gad1/expression?section=6&level=2");
      const auto answer = c.Post("/api/query", R"({"section": 6, "regions": ["TH"], "target": "high", "top": 3})", "application/json");
      if (map && map->status == 200 && answer && answer->status == 200) ++ok;
    }
  };
  {
    std::unique_lock lock(mutex);
    changed.wait(lock, [&] { return locked; });
  }
  std::vector<std::thread> readers;
  for (int t = 0; t < 4; ++t) readers.emplace_back(read, 5);
  for (auto& r : readers) r.join();
  EXPECT_EQ(ok, 20) << "every read answered while the write lock was held";
  {
    std::lock_guard lock(mutex);
    readers_done = true;
    changed.notify_all();
  }
  readers.clear();
  for (int t = 0; t < 4; ++t) readers.emplace_back(read, 10);  // while the images are added
  writer.join();
  for (auto& r : readers) r.join();
  EXPECT_EQ(ok, 60);
  const json hot_spot = query({{"section", 6}, {"regions", {"Thalamus"}}, {"target", "high"},
                               {"region_paint", {{"level", 1}, {"quads", {16}}}}, {"top", 7}});
  ASSERT_EQ(hot_spot["results"].size(), 7u);
  EXPECT_EQ(hot_spot["results"][6]["gene"], "Zz5");
  EXPECT_EQ(hot_spot["results"][6]["error"], 0.0);
}

// Saving a fit re-counts from the image file: one that is not the ingested image (here:
// a test picture stored under a made-up content hash) is refused and nothing changes.
TEST(DatabaseBackendSave, RefusesAnImageWhoseFileChanged) {
  const auto file = make_database(std::filesystem::temp_directory_path() / fmt::format("geneatlas_server_save_{}", ::getpid()));
  DatabaseBackend backend(file);
  const ImageSummary before = backend.image(1);
  const Positions fitted = backend.fitted_control_points(1);
  Positions points = fitted;
  points(0, 0) += 1;
  try {
    backend.save_fit(1, points);
    ADD_FAILURE() << "saved a fit of a changed file";
  } catch (const HttpError& e) {
    EXPECT_EQ(e.status(), 409);
    EXPECT_NE(std::string(e.what()).find("has changed since it was ingested"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(backend.fitted_control_points(1) == fitted);
  EXPECT_EQ(backend.image(1).cells, before.cells);
  EXPECT_FALSE(backend.image(1).corrected);
  std::filesystem::remove_all(file.parent_path());
}

// A fit saved by another process (here: another connection writing the re-count that
// pipeline::recount_image writes) is noticed through the store's per-section change count:
// the next multi-resolution query prunes with the new coarse data, not with that of the
// sources pooled before. Target none over level-1 quad 16, where Npy is high: Npy's
// pooled bound is far above 0, its new counts (no expression) make its error 0.
TEST(DatabaseBackendSave, NoticesAFitSavedByAnotherConnection) {
  const auto file = make_database(std::filesystem::temp_directory_path() / fmt::format("geneatlas_server_other_{}", ::getpid()));
  DatabaseBackend backend(file);
  const auto ranking = [&](int top, bool exhaustive) {
    QueryRequest request;
    request.section = 6;
    request.region_paint = query::QuadSet{1, {16}};
    request.target = QueryRequest::Target::uniform;
    request.uniform_level = query::Level::none;
    request.top = top;
    request.exhaustive = exhaustive;
    return backend.query(request).results;
  };
  const auto has_npy = [](const std::vector<RankedGene>& results) {
    return std::any_of(results.begin(), results.end(), [](const RankedGene& m) { return m.gene == "Npy"; });
  };
  const auto before = ranking(1000, true);
  const auto unexpressed = std::count_if(before.begin(), before.end(), [](const RankedGene& m) { return m.error == 0; });
  const int top = static_cast<int>(unexpressed) + 1;
  ASSERT_LT(top, static_cast<int>(before.size())) << "another gene must rank below Npy's new error";
  ASSERT_FALSE(has_npy(ranking(top, false)));  // also fills the pool of sources

  {
    auto other = store::Database::open(file, store::OpenMode::read_write);
    const auto images = other.images(other.find_gene("Npy")->id, 6);
    ASSERT_EQ(images.size(), 1u);
    store::CountGrid nothing{5, std::vector<store::CellCounts>(test::test_genes()[0].level5.size(),
                                                                store::CellCounts{0, 0, 0, test::kTestCellsPerQuad})};
    other.update_image_fit(images[0].id, images[0].fit, images[0].fit_error, store::ImageStatus::ok, {}, nothing);
  }
  const auto exhaustive = ranking(top, true);
  EXPECT_TRUE(has_npy(exhaustive)) << "Npy's new counts hold no expression at quad 16";
  const auto multi = ranking(top, false);
  ASSERT_EQ(multi.size(), exhaustive.size());
  for (std::size_t i = 0; i < multi.size(); ++i) {
    EXPECT_EQ(multi[i].gene, exhaustive[i].gene) << "rank " << i << ": the pooled sources are stale";
    EXPECT_EQ(multi[i].error, exhaustive[i].error) << "rank " << i;
  }
  std::filesystem::remove_all(file.parent_path());
}

// Runs `sql` on `file` outside the store's checks: what an older build or a damaged disk left.
void tamper(const std::filesystem::path& file, const char* sql) {
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &raw), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(raw, sql, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(raw);
  sqlite3_close(raw);
}

// Issue 19: one gene named with the bytes FF FE made /api/genes, /api/images and that
// gene's endpoints answer 500 "invalid UTF-8 byte" for everyone; damaged count data was
// answered 400, as if the client had erred.
TEST(DatabaseBackendDamage, BadTextIsServedReplacedAndDamagedCountsAre500) {
  const auto folder = std::filesystem::temp_directory_path() / fmt::format("geneatlas_server_damage_{}", ::getpid());
  const auto file = make_database(folder);
  tamper(file, "UPDATE genes SET name = CAST(X'67FFFE' AS TEXT) WHERE name = 'Gad1'");
  OpenedDatabase data = open_database(file);
  ServerOptions options;
  options.port = 0;
  Server server(std::move(data.sections), options, data.backend);
  const int port = server.bind();
  std::thread running([&] { server.run(); });
  httplib::Client c("127.0.0.1", port);
  for (const char* path : {"/api/genes?prefix=g", "/api/images?section=6"}) {
    const auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 200) << path << ": " << r->body;
    EXPECT_NE(r->body.find("g\xEF\xBF\xBD\xEF\xBF\xBD"), std::string::npos) << "U+FFFD for each bad byte: " << r->body;
  }
  tamper(file, "UPDATE counts SET data = X'00' WHERE image_id = (SELECT i.id FROM images i JOIN genes g ON "
               "g.id = i.gene_id WHERE g.name = 'Npy')");
  const auto counts = c.Get("/api/genes/Npy/expression?section=6&level=0");
  ASSERT_TRUE(counts);
  EXPECT_EQ(counts->status, 500) << counts->body;
  EXPECT_NE(counts->body.find("the database holds damaged data"), std::string::npos) << counts->body;
  EXPECT_EQ(c.Get("/api/genes/Epha4/expression?section=6&level=0")->status, 200);  // the rest is served
  server.stop();
  running.join();
  std::filesystem::remove_all(folder);
}

TEST(OpenDatabase, RefusesAFileThatIsNotOne) {
  const auto file = std::filesystem::temp_directory_path() / fmt::format("geneatlas_not_a_db_{}.db", ::getpid());
  std::ofstream(file) << "hello";
  EXPECT_THROW(open_database(file), Error);
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace geneatlas::server
