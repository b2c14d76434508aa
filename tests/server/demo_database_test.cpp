// `serve --db` on a copy of the small demo database (CTest fixture demo_database): a saved
// fit is re-counted and the very next query uses the new counts, both when the image keeps
// its id in the queries (a used image corrected) and when it joins them (a flagged image
// whose correction fits within 8%); and a multi-resolution query after a saved fit prunes
// with the new coarse data, not that of the sources pooled before the save.
#include "geneatlas/server/http_server.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "geneatlas/query/store_source.h"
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
    file_ = dir_ / "demo.db";
    fs::copy_file(demo, file_, fs::copy_options::overwrite_existing);
    if (fs::exists(demo.string() + "-wal"))
      fs::copy_file(demo.string() + "-wal", file_.string() + "-wal", fs::copy_options::overwrite_existing);
    {
      // Stored query summaries, so that a stale one would be read back after a re-count.
      auto db = store::Database::open(file_, store::OpenMode::read_write);
      query::store_query_summaries(db);
    }
    OpenedDatabase data = open_database(file_);
    for (const atlas::Atlas& a : data.sections)
      if (a.section == 6) mesh_ = a.mesh;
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
  // The ranked genes of target `level` over level-0 quad `quad` of section 6.
  json ranking(int quad, const std::string& level, int top, bool exhaustive) {
    const json body = {{"section", 6}, {"region_paint", {{"level", 0}, {"quads", {quad}}}}, {"target", level},
                       {"top", top}, {"exhaustive", exhaustive}};
    const auto r = httplib::Client("127.0.0.1", port_).Post("/api/query", body.dump(), "application/json");
    EXPECT_TRUE(r && r->status == 200) << (r ? r->body : "no response");
    return r && r->status == 200 ? json::parse(r->body)["results"] : json::array();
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
  fs::path file_;
  mesh::QuadMesh mesh_;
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

// The level-0 quads of `mesh` whose 1-ring (the quads sharing a vertex with it) has no
// vertex on the mesh boundary, each with the vertices of its 1-ring. Subdivision is affine
// invariant and local, so scaling a 1-ring's vertices about the quad's centre scales the
// quad's level-5 quads alike, and leaves the outline (and the fit error) as it was.
std::map<int, std::set<int>> interior_rings(const mesh::QuadMesh& mesh) {
  std::map<std::pair<int, int>, int> edge_uses;
  for (const auto& quad : mesh.quads)
    for (int i = 0; i < 4; ++i) ++edge_uses[std::minmax(quad[i], quad[(i + 1) % 4])];
  std::set<int> boundary;
  for (const auto& [edge, uses] : edge_uses)
    if (uses == 1) boundary.insert({edge.first, edge.second});
  std::map<int, std::set<int>> out;
  for (int q = 0; q < mesh.num_quads(); ++q) {
    std::set<int> ring;
    for (const auto& other : mesh.quads)
      if (std::any_of(other.begin(), other.end(), [&](int v) { return std::count(mesh.quads[q].begin(), mesh.quads[q].end(), v); }))
        ring.insert(other.begin(), other.end());
    if (std::none_of(ring.begin(), ring.end(), [&](int v) { return boundary.contains(v); })) out[q] = ring;
  }
  return out;
}

TEST_F(DemoServer, MultiResolutionQueryAfterASavedFitPrunesWithTheNewCounts) {
  // Target none over one level-0 quad: a gene's error there is its expression there. Find
  // the quad and used image where that gene's expression is highest above the next
  // expressing gene's; shrinking the quad's 1-ring to 3% empties the quad of the image's
  // cells, so the gene must join the genes without expression there at the top, while its
  // pooled coarse data still bounds it above the k-th (target none: the level-0 band sums
  // are the exact error). k = the genes without expression there + 1.
  std::map<std::string, json> used;
  for (const json& image : get("/api/images?section=6"))
    if (image["used"]) used[image["gene"].get<std::string>()] = image;
  ASSERT_GE(used.size(), 2u);
  // Chosen from the level-0 averages, then checked with the queries' own errors.
  std::map<std::string, json> averages;
  for (const auto& [gene, image] : used) averages[gene] = get(fmt::format("/api/genes/{}/expression?section=6&level=0", gene))["average"];
  struct Candidate {
    double margin;
    int quad, top;
    std::string gene;
  };
  std::vector<Candidate> candidates;
  const auto rings = interior_rings(mesh_);
  for (const auto& [quad, ring] : rings) {
    std::vector<std::pair<double, std::string>> by_average;
    for (const auto& [gene, average] : averages)
      by_average.emplace_back(average[quad].is_number() ? average[quad].get<double>() : 0, gene);
    std::sort(by_average.rbegin(), by_average.rend());
    const auto unexpressed = std::count_if(by_average.begin(), by_average.end(), [](const auto& a) { return a.first <= 0; });
    const auto expressing = static_cast<std::ptrdiff_t>(by_average.size()) - unexpressed;
    if (expressing < 2) continue;  // another expressing gene must rank below the emptied one
    candidates.push_back({by_average[0].first - by_average[expressing - 1].first, quad, static_cast<int>(unexpressed) + 1,
                          by_average[0].second});
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) { return x.margin > y.margin; });
  // The first candidate whose shrunk 1-ring turns no level-0 quad over (the save refuses folds).
  const auto shrunk = [&](const Candidate& c, json points) {
    double cx = 0, cy = 0;
    for (int v : mesh_.quads[c.quad]) cx += points[2 * v].get<double>() / 4, cy += points[2 * v + 1].get<double>() / 4;
    constexpr double kScale = 0.03;
    for (int v : rings.at(c.quad)) {
      points[2 * v] = cx + kScale * (points[2 * v].get<double>() - cx);
      points[2 * v + 1] = cy + kScale * (points[2 * v + 1].get<double>() - cy);
    }
    return points;
  };
  const auto signed_area = [&](const json& points, int q) {
    double area = 0;
    for (int i = 0; i < 4; ++i) {
      const int u = mesh_.quads[q][i], v = mesh_.quads[q][(i + 1) % 4];
      area += points[2 * u].get<double>() * points[2 * v + 1].get<double>() - points[2 * v].get<double>() * points[2 * u + 1].get<double>();
    }
    return area;
  };
  const Candidate* chosen = nullptr;
  json points;
  for (const Candidate& c : candidates) {
    const json original = get(fmt::format("/api/images/{}/fit", used.at(c.gene)["id"].get<int>()))["control_points"];
    const json moved = shrunk(c, original);
    bool folds = false;
    for (int q = 0; q < mesh_.num_quads() && !folds; ++q) folds = signed_area(original, q) * signed_area(moved, q) <= 0;
    if (!folds) {
      chosen = &c, points = moved;
      break;
    }
  }
  ASSERT_NE(chosen, nullptr) << candidates.size() << " interior quads with two expressing genes, each shrink folds";
  const int best_quad = chosen->quad, top = chosen->top;
  const std::string best_gene = chosen->gene;
  const json before = ranking(best_quad, "none", 1000, true);
  ASSERT_EQ(before.size(), used.size());
  ASSERT_EQ(before.back()["gene"], best_gene);
  ASSERT_GT(before[top - 1]["error"].get<double>(), 0) << "another expressing gene could tie with the emptied quad";
  ASSERT_GT(before.back()["error"].get<double>(), before[top - 1]["error"].get<double>()) << "a stale bound would not prune";
  const json warm = ranking(best_quad, "none", top, false);  // warms the pool of sources
  EXPECT_TRUE(std::none_of(warm.begin(), warm.end(), [&](const json& r) { return r["gene"] == best_gene; }));

  const json image = used.at(best_gene);
  const json saved = save(image, points);
  ASSERT_EQ(saved["used"], true) << "the shrunk quad must not change the outline, nor the image chosen";

  const json exhaustive = ranking(best_quad, "none", top, true);
  ASSERT_EQ(exhaustive.size(), static_cast<std::size_t>(top));
  EXPECT_TRUE(std::any_of(exhaustive.begin(), exhaustive.end(), [&](const json& r) { return r["gene"] == best_gene; }))
      << "the shrunk quad holds almost no cells of " << best_gene;
  EXPECT_EQ(ranking(best_quad, "none", top, false), exhaustive) << "the multi-resolution search used stale bounds";

  // A source opened afresh reads no stale stored summary: the re-count dropped the image's.
  const query::DatabaseSource fresh(
      std::make_shared<const store::Database>(store::Database::open(file_, store::OpenMode::read_only)), 6);
  EXPECT_EQ(fresh.genes_summarized_at_open(), 1);
}

}  // namespace
}  // namespace geneatlas::server
