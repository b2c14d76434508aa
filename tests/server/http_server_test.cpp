// The HTTP API over a real socket: status codes and JSON for good and hostile requests.
#include "geneatlas/server/http_server.h"

#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "server/test_atlas.h"

namespace geneatlas::server {
namespace {

using nlohmann::json;

constexpr const char* kToken = "correct horse battery staple";

class ServerFixture : public ::testing::Test {
 protected:
  void start(ServerOptions options) {
    options.port = 0;  // a free port
    server_ = std::make_unique<Server>(test::server_test_atlases(), options);
    port_ = server_->bind();
    thread_ = std::thread([this] { server_->run(); });
  }
  void SetUp() override {
    ServerOptions options;
    options.token = kToken;
    options.max_body_bytes = 64 * 1024;
    start(options);
  }
  void TearDown() override {
    server_->stop();
    thread_.join();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_url_encode(false);  // send hostile paths exactly as written
    return c;
  }
  static json body_of(const httplib::Result& r) { return json::parse(r->body); }
  // The response has this status and a JSON {"error": ...} containing `words`.
  static void expect_error(const httplib::Result& r, int status, const std::string& words) {
    ASSERT_TRUE(r) << "no response";
    EXPECT_EQ(r->status, status) << r->body;
    const json body = json::parse(r->body, nullptr, false);
    ASSERT_TRUE(body.is_object()) << r->body;
    ASSERT_TRUE(body.contains("error")) << r->body;
    EXPECT_NE(body["error"].get<std::string>().find(words), std::string::npos) << r->body;
  }
  httplib::Result post_query(const std::string& body) { return client().Post("/api/query", body, "application/json"); }

  std::unique_ptr<Server> server_;
  std::thread thread_;
  int port_ = 0;
};

TEST_F(ServerFixture, HealthAndSections) {
  auto r = client().Get("/api/health");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_of(r)["writable"], true);

  r = client().Get("/api/sections");
  ASSERT_TRUE(r);
  const json sections = body_of(r);
  ASSERT_EQ(sections.size(), 2u);
  EXPECT_EQ(sections[0]["section"], 6);
  EXPECT_EQ(sections[0]["num_quads"], 64);
  EXPECT_EQ(sections[1]["section"], 11);
  EXPECT_EQ(sections[0]["bounds"], json({0.0, 0.0, 8 * test::kTestCellUm, 8 * test::kTestCellUm}));
}

TEST_F(ServerFixture, RegionsAndLookupByAnyName) {
  auto r = client().Get("/api/sections/6/regions");
  ASSERT_TRUE(r);
  const json regions = body_of(r);
  ASSERT_EQ(regions.size(), 3u);
  int total = 0;
  for (const json& region : regions) total += region["num_quads"].get<int>();
  EXPECT_EQ(total, 64);
  EXPECT_EQ(regions[1]["name"], "Thalamus");
  EXPECT_EQ(regions[1]["num_quads"], 16);  // lower-right quarter of the 8 x 8 grid

  for (const char* name : {"Thalamus", "thalamus", "TH", "VPM"}) {
    r = client().Get(std::string("/api/sections/6/regions/") + name);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200) << name;
    EXPECT_EQ(body_of(r)["id"], 1) << name;
  }
  expect_error(client().Get("/api/sections/6/regions/Cerebellum"), 404, "no region \"Cerebellum\"");
  expect_error(client().Get("/api/sections/7/regions"), 404, "sections are 6, 11");
  expect_error(client().Get("/api/sections/six/regions"), 400, "not an integer");
  expect_error(client().Get("/api/sections/99999999999999999999"), 400, "not an integer");
}

TEST_F(ServerFixture, MeshAtALevel) {
  auto r = client().Get("/api/sections/6/mesh?level=2");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const json mesh = body_of(r);
  EXPECT_EQ(mesh["level"], 2);
  ASSERT_EQ(mesh["quads"].size(), 4u * 64 * 16);
  ASSERT_EQ(mesh["quad_regions"].size(), 64u * 16);
  // Quad-tree order: a level-2 quad q descends from level-0 quad q / 16 and keeps its region.
  const json level0 = body_of(client().Get("/api/sections/6/mesh?level=0"));
  for (int q = 0; q < 64 * 16; ++q) ASSERT_EQ(mesh["quad_regions"][q], level0["quad_regions"][q / 16]) << q;
  // Vertices: (8 * 4 + 1)^2 on a regular grid refined twice.
  EXPECT_EQ(mesh["vertices"].size(), 2u * 33 * 33);
  EXPECT_EQ(mesh["control_points"].size(), 2u * 81);
  // The horizontal crease at y = 4 cells is straight, so its limit curve stays on that line;
  // the vertical one at x = 4 cells likewise.
  int straight_curves = 0;
  for (const json& curve : mesh["curves"]) {
    if (curve["right_region"] < 0) continue;  // outer boundary
    const json& p = curve["points"];
    const bool horizontal = p[1] == p[3];
    for (std::size_t i = 0; i < p.size(); i += 2)
      EXPECT_DOUBLE_EQ(horizontal ? p[i + 1].get<double>() : p[i].get<double>(), 4 * test::kTestCellUm);
    ++straight_curves;
  }
  EXPECT_GE(straight_curves, 3);  // left and right arm of the horizontal crease, and the vertical one

  expect_error(client().Get("/api/sections/6/mesh?level=6"), 400, "outside [0, 5]");
  expect_error(client().Get("/api/sections/6/mesh?level=-1"), 400, "outside");
  expect_error(client().Get("/api/sections/6/mesh?level=two"), 400, "not an integer");
}

// Applies curve stencils to flat control points: the points of curve c.
std::vector<double> apply_stencil(const json& curve, const std::vector<double>& control) {
  std::vector<double> out;
  const auto& offsets = curve["offsets"];
  for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
    double x = 0, y = 0;
    for (int t = offsets[i]; t < offsets[i + 1].get<int>(); ++t) {
      const int column = curve["columns"][t];
      const double w = curve["weights"][t];
      x += w * control[2 * column];
      y += w * control[2 * column + 1];
    }
    out.push_back(x);
    out.push_back(y);
  }
  return out;
}

TEST_F(ServerFixture, CurveStencilsReproduceTheMeshCurvesAndFollowMovedControlPoints) {
  const json mesh = body_of(client().Get("/api/sections/6/mesh?level=3"));
  auto r = client().Get("/api/sections/6/curve_stencils?level=3");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const json stencils = body_of(r);
  ASSERT_EQ(stencils["curves"].size(), mesh["curves"].size());
  const std::vector<double> control = mesh["control_points"];
  for (std::size_t c = 0; c < mesh["curves"].size(); ++c) {
    const std::vector<double> expected = mesh["curves"][c]["points"];
    const std::vector<double> got = apply_stencil(stencils["curves"][c], control);
    ASSERT_EQ(got.size(), expected.size());
    for (std::size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], expected[i], 1e-9);
  }
  // Rows sum to one, so moving every control point by d moves every curve point by d.
  std::vector<double> moved = control;
  for (std::size_t i = 0; i < moved.size(); i += 2) moved[i] += 123.0, moved[i + 1] -= 45.0;
  for (std::size_t c = 0; c < mesh["curves"].size(); ++c) {
    const std::vector<double> expected = mesh["curves"][c]["points"];
    const std::vector<double> got = apply_stencil(stencils["curves"][c], moved);
    for (std::size_t i = 0; i < got.size(); i += 2) {
      EXPECT_NEAR(got[i], expected[i] + 123.0, 1e-9);
      EXPECT_NEAR(got[i + 1], expected[i + 1] - 45.0, 1e-9);
    }
  }
}

TEST_F(ServerFixture, PageAssets) {
  auto r = client().Get("/");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/html; charset=utf-8");
  EXPECT_NE(r->body.find("<canvas"), std::string::npos);
  r = client().Get("/app.js");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
  expect_error(client().Get("/no-such-file.js"), 404, "no page asset");
  expect_error(client().Get("/api/no-such-endpoint"), 404, "no API endpoint");
}

TEST_F(ServerFixture, PathTraversalIsRefused) {
  for (const char* path : {"/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/%2E%2E%2Fetc%2Fpasswd",
                           "/js/../../../etc/passwd", "/%252e%252e/etc/passwd", "/./index.html",
                           "/..%5c..%5cetc%5cpasswd", "/index.html%00.js"}) {
    const auto r = client().Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 400) << path << ": " << r->body;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << path;
    EXPECT_TRUE(json::parse(r->body, nullptr, false).contains("error")) << path;
  }
}

TEST_F(ServerFixture, QueryBodiesAreValidated) {
  expect_error(post_query("{\"section\": 6,"), 400, "not valid JSON");
  expect_error(post_query(""), 400, "empty");
  expect_error(post_query("[1, 2]"), 400, "must be a JSON object");
  expect_error(post_query(std::string(40, '[') + std::string(40, ']')), 400, "nests deeper");
  expect_error(post_query(R"({"section": 7, "regions": ["Thalamus"], "target": "high"})"), 404, "unknown section 7");
  expect_error(post_query(R"({"section": "6", "regions": ["Thalamus"], "target": "high"})"), 400, "must be an integer");
  expect_error(post_query(R"({"section": 6, "regions": ["Cerebellum"], "target": "high"})"), 404, "no region \"Cerebellum\"");
  expect_error(post_query(R"({"section": 6, "target": "high"})"), 400, "selects no quads");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": "hot"})"), 400, "not an expression level");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": "high", "top": 0})"), 400, "top 0");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": "high", "norm": "l2"})"), 400, "norm \"l2\"");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": "high", "colour": 1})"), 400, "unknown key \"colour\"");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 2, "quads": []}}})"), 400, "is empty");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 2, "quads": [[1024, "high"]]}}})"), 400, "not a quad id");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 9, "quads": [[1, "high"]]}}})"), 400, "outside [0, 5]");
  expect_error(post_query(R"({"section": 6, "region_paint": {"level": 1, "quads": [3, 3]}, "target": "low"})"), 400, "twice");
  // A valid query passes validation and reaches the (missing) database.
  expect_error(post_query(R"({"section": 6, "regions": ["Thalamus"], "target": {"paint": {"level": 3, "quads": [[1, "high"], [0, "high"]]}}, "norm": "chi2", "top": 5})"), 503, "no expression database");
}

TEST_F(ServerFixture, HugeBodiesGet413) {
  expect_error(post_query(std::string(65 * 1024, ' ')), 413, "too large");
}

TEST_F(ServerFixture, SavingAFitNeedsTheToken) {
  const std::string fit = R"({"control_points": [0, 0]})";
  expect_error(client().Put("/api/images/3/fit", fit, "application/json"), 401, "Authorization");
  httplib::Headers wrong = {{"Authorization", "Bearer correct horse battery stapl"}};
  expect_error(client().Put("/api/images/3/fit", wrong, fit, "application/json"), 403, "wrong token");
  httplib::Headers longer = {{"Authorization", std::string("Bearer ") + kToken + "!"}};
  expect_error(client().Put("/api/images/3/fit", longer, fit, "application/json"), 403, "wrong token");
  httplib::Headers right = {{"Authorization", std::string("Bearer ") + kToken}};
  expect_error(client().Put("/api/images/x/fit", right, fit, "application/json"), 400, "not a non-negative integer");
  expect_error(client().Put("/api/images/3/fit", right, "{bad", "application/json"), 400, "not valid JSON");
  expect_error(client().Put("/api/images/3/fit", right, fit, "application/json"), 503, "no expression database");
}

TEST_F(ServerFixture, ManyConcurrentReaders) {
  std::vector<std::thread> readers;
  std::atomic<int> ok{0};
  for (int t = 0; t < 12; ++t)
    readers.emplace_back([&, t] {
      for (int i = 0; i < 10; ++i) {
        const auto r = client().Get(fmt::format("/api/sections/{}/mesh?level={}", t % 2 ? 6 : 11, i % 4));
        if (r && r->status == 200 && json::parse(r->body).contains("quads")) ++ok;
      }
    });
  for (auto& t : readers) t.join();
  EXPECT_EQ(ok, 120);
}

TEST(ReadOnlyServer, RefusesWrites) {
  ServerOptions options;
  options.port = 0;
  Server server(test::server_test_atlases(), options);
  const int port = server.bind();
  std::thread thread([&] { server.run(); });
  httplib::Client c("127.0.0.1", port);
  const auto r = c.Put("/api/images/3/fit", {{"Authorization", "Bearer "}}, "{}", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_NE(r->body.find("read-only"), std::string::npos);
  server.stop();
  thread.join();
}

TEST(MeshLimit, LevelsBeyondTheQuadBudgetAre400) {
  ServerOptions options;
  options.port = 0;
  options.max_mesh_quads = 5000;  // 64 level-0 quads: level 3 has 4096, level 4 16384
  Server server(test::server_test_atlases(), options);
  const int port = server.bind();
  std::thread thread([&] { server.run(); });
  httplib::Client c("127.0.0.1", port);
  auto r = c.Get("/api/sections/6/mesh?level=3");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  r = c.Get("/api/sections/6/mesh?level=4");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(r->body.find("16384 quads"), std::string::npos) << r->body;
  r = c.Get("/api/sections/6/curve_stencils");  // the default level follows the budget
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(json::parse(r->body)["level"], 3);
  EXPECT_EQ(json::parse(c.Get("/api/sections/6")->body)["max_mesh_level"], 3);
  server.stop();
  thread.join();
}

TEST(SecretsEqual, ComparesWholeStrings) {
  EXPECT_TRUE(secrets_equal("abc", "abc"));
  EXPECT_TRUE(secrets_equal("", ""));
  EXPECT_FALSE(secrets_equal("abc", "abd"));
  EXPECT_FALSE(secrets_equal("abc", "ab"));
  EXPECT_FALSE(secrets_equal("ab", "abc"));
  EXPECT_FALSE(secrets_equal("", "a"));
  EXPECT_FALSE(secrets_equal(std::string("a\0b", 3), "a"));
}

}  // namespace
}  // namespace geneatlas::server
