// `serve --db` on a copy of the small demo database (CTest fixture demo_database): a saved
// fit is re-counted and the very next query uses the new counts, both when the image keeps
// its id in the queries (a used image corrected) and when it joins them (a flagged image
// whose correction fits within 8%).
#include "geneatlas/server/http_server.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "geneatlas/server/open_database.h"

namespace geneatlas::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kToken = "demo-token";

class DemoServer : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path demo = GENEATLAS_DEMO_DB;
    if (!fs::exists(demo)) GTEST_SKIP() << demo << " is missing (CTest fixture demo_database)";
    dir_ = fs::temp_directory_path() / fmt::format("geneatlas_demo_server_{}", ::getpid());
    fs::create_directories(dir_);
    const fs::path file = dir_ / "demo.db";
    fs::copy_file(demo, file, fs::copy_options::overwrite_existing);
    if (fs::exists(demo.string() + "-wal"))
      fs::copy_file(demo.string() + "-wal", file.string() + "-wal", fs::copy_options::overwrite_existing);
    OpenedDatabase data = open_database(file);
    ServerOptions options;
    options.port = 0;
    options.token = kToken;
    server_ = std::make_unique<Server>(std::move(data.sections), options, data.backend);
    port_ = server_->bind();
    thread_ = std::thread([this] { server_->run(); });
  }
  void TearDown() override {
    if (server_) {
      server_->stop();
      thread_.join();
    }
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  json get(const std::string& path) {
    const auto r = httplib::Client("127.0.0.1", port_).Get(path);
    EXPECT_TRUE(r && r->status == 200) << path << ": " << (r ? r->body : "no response");
    return r && r->status == 200 ? json::parse(r->body) : json();
  }
  // Every gene's error over the whole section (all level-0 quads), target high.
  std::map<std::string, double> errors() {
    const int n0 = get("/api/sections/6")["num_quads"];
    std::vector<int> all(n0);
    for (int q = 0; q < n0; ++q) all[q] = q;
    const json body = {{"section", 6}, {"region_paint", {{"level", 0}, {"quads", all}}}, {"target", "high"},
                       {"top", 1000}, {"exhaustive", true}};
    const auto r = httplib::Client("127.0.0.1", port_).Post("/api/query", body.dump(), "application/json");
    EXPECT_TRUE(r && r->status == 200) << (r ? r->body : "no response");
    std::map<std::string, double> out;
    if (!r || r->status != 200) return out;
    const json answer = json::parse(r->body);
    for (const json& m : answer["results"]) out[m["gene"].get<std::string>()] = m["error"].get<double>();
    return out;
  }
  json save(const json& image, const json& control_points) {
    const httplib::Headers token = {{"Authorization", std::string("Bearer ") + kToken}};
    httplib::Client client("127.0.0.1", port_);
    client.set_read_timeout(120);  // the re-count analyses the image again
    const auto r = client.Put(fmt::format("/api/images/{}/fit", image["id"].get<int>()), token,
                            json({{"control_points", control_points}}).dump(), "application/json");
    EXPECT_TRUE(r && r->status == 200) << (r ? r->body : "no response");
    return r && r->status == 200 ? json::parse(r->body) : json();
  }

  fs::path dir_;
  std::unique_ptr<Server> server_;
  std::thread thread_;
  int port_ = 0;
};

TEST_F(DemoServer, QueriesUseTheCountsOfASavedFit) {
  json used, flagged;
  for (const json& image : get("/api/images?section=6")) {
    if (image["used"] && used.is_null()) used = image;
    if (image["status"] == "flagged" && image["fit_error"].is_number() && image["fit_error"] < 0.08) flagged = image;
  }
  ASSERT_FALSE(used.is_null());
  const std::string gene = used["gene"];
  const std::map<std::string, double> before = errors();
  ASSERT_TRUE(before.contains(gene)) << before.size() << " genes ranked";

  // Move the control point nearest the middle of the used image's mesh.
  json points = get(fmt::format("/api/images/{}/fit", used["id"].get<int>()))["control_points"];
  const std::size_t n = points.size() / 2;
  double cx = 0, cy = 0;
  for (std::size_t i = 0; i < n; ++i) cx += points[2 * i].get<double>() / n, cy += points[2 * i + 1].get<double>() / n;
  std::size_t middle = 0;
  const auto distance = [&](std::size_t i) { return std::hypot(points[2 * i].get<double>() - cx, points[2 * i + 1].get<double>() - cy); };
  for (std::size_t i = 1; i < n; ++i)
    if (distance(i) < distance(middle)) middle = i;
  points[2 * middle] = points[2 * middle].get<double>() + 30;
  const json saved = save(used, points);
  EXPECT_EQ(saved["corrected"], true);
  EXPECT_EQ(get(fmt::format("/api/images/{}/fit", used["id"].get<int>()))["control_points"][2 * middle], points[2 * middle]);
  const std::map<std::string, double> after = errors();
  ASSERT_TRUE(after.contains(gene));
  EXPECT_NE(after.at(gene), before.at(gene)) << "the query used the old counts";
  for (const auto& [other, error] : before) {
    if (other != gene) {
      EXPECT_EQ(after.at(other), error) << other;
    }
  }

  if (flagged.is_null()) GTEST_SKIP() << "the demo database has no flagged image with a good final fit";
  const std::string flagged_gene = flagged["gene"];
  EXPECT_FALSE(after.contains(flagged_gene)) << "flagged images are not queried";
  const json unflagged = save(flagged, get(fmt::format("/api/images/{}/fit", flagged["id"].get<int>()))["control_points"]);
  EXPECT_EQ(unflagged["status"], "ok");
  EXPECT_EQ(unflagged["used"], true);
  EXPECT_TRUE(errors().contains(flagged_gene));
}

}  // namespace
}  // namespace geneatlas::server
