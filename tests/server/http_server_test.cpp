// The HTTP API over a real socket: status codes and JSON for good and hostile requests.
#include "geneatlas/server/http_server.h"

#include <atomic>
#include <chrono>
#include <thread>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include <opencv2/imgcodecs.hpp>

#include "geneatlas/core/error.h"
#include "geneatlas/server/overlay.h"
#include "server/fake_backend.h"
#include "server/running_server.h"
#include "server/test_atlas.h"

namespace geneatlas::server {
namespace {

using nlohmann::json;
using test::RawClient;
using test::RunningServer;
using test::status_of;
using test::body_of_raw;

constexpr const char* kToken = "correct horse battery staple";

ServerOptions fixture_options() {
  ServerOptions options;
  options.token = kToken;
  options.max_body_bytes = 64 * 1024;
  return options;
}

class ServerFixture : public ::testing::Test {
 protected:
  httplib::Client client() const { return running_.client(); }
  static json body_of(const httplib::Result& r) { return json::parse(r->body); }
  // The JSON body of a GET that must answer 200 (null, with a test failure, otherwise).
  json get_json(const std::string& path) const {
    const auto r = client().Get(path);
    EXPECT_TRUE(r && r->status == 200) << path << ": " << (r ? r->body : "no response");
    return r && r->status == 200 ? json::parse(r->body) : json();
  }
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

  RunningServer running_{fixture_options(), std::make_shared<test::FakeBackend>()};
};

TEST_F(ServerFixture, HealthAndSections) {
  const json health = get_json("/api/health");
  EXPECT_EQ(health["writable"], true);
  EXPECT_EQ(health["database"], true);

  const json sections = get_json("/api/sections");
  ASSERT_EQ(sections.size(), 2u);
  EXPECT_EQ(sections[0]["section"], 6);
  EXPECT_EQ(sections[0]["num_quads"], 64);
  EXPECT_EQ(sections[1]["section"], 11);
  EXPECT_EQ(sections[0]["bounds"], json({0.0, 0.0, 8 * test::kTestCellUm, 8 * test::kTestCellUm}));
}

TEST_F(ServerFixture, RegionsAndLookupByAnyName) {
  const json regions = get_json("/api/sections/6/regions");
  ASSERT_EQ(regions.size(), 3u);
  int total = 0;
  for (const json& region : regions) total += region["num_quads"].get<int>();
  EXPECT_EQ(total, 64);
  EXPECT_EQ(regions[1]["name"], "Thalamus");
  EXPECT_EQ(regions[1]["num_quads"], 16);  // lower-right quarter of the 8 x 8 grid

  for (const char* name : {"Thalamus", "thalamus", "TH", "VPM"})
    EXPECT_EQ(get_json(std::string("/api/sections/6/regions/") + name)["id"], 1) << name;
}

TEST_F(ServerFixture, MeshAtALevel) {
  const json mesh = get_json("/api/sections/6/mesh?level=2");
  ASSERT_FALSE(mesh.is_null());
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
  const json stencils = get_json("/api/sections/6/curve_stencils?level=3");
  ASSERT_FALSE(stencils.is_null());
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
}

// Every GET that names something unknown or passes a bad parameter: status and message.
TEST_F(ServerFixture, BadGetRequests) {
  struct Case {
    std::string path;
    int status;
    std::string words;
  };
  const std::vector<Case> cases = {
      {"/api/sections/6/regions/Cerebellum", 404, "no region \"Cerebellum\""},
      {"/api/sections/7/regions", 404, "sections are 6, 11"},
      {"/api/sections/six/regions", 400, "not an integer"},
      {"/api/sections/99999999999999999999", 400, "not an integer"},
      {"/api/genes/Npy/expression?level=2", 400, "section is required"},
      {"/api/genes/Nope/expression?section=6", 404, "no gene \"Nope\""},
      {"/api/genes/Npy/expression?section=11", 404, "no image at section 11"},
      {"/api/genes/Npy/expression?section=6&level=6", 400, "outside [0, 5]"},
      {"/api/sections/6/mesh?level=6", 400, "outside [0, 5]"},
      {"/api/sections/6/mesh?level=-1", 400, "outside"},
      {"/api/sections/6/mesh?level=two", 400, "not an integer"},
      {"/no-such-file.js", 404, "no page asset"},
      {"/api/no-such-endpoint", 404, "no API endpoint"},
      {"/api/genes?prefix=n&limit=0", 400, "limit=0 is outside [1, 200]"},
      {"/api/images/777", 404, "no image 777"},
      {"/api/images/-3", 400, "not a non-negative integer"},
      {"/api/images?section=5", 404, "unknown section 5"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.path);
    expect_error(client().Get(c.path), c.status, c.words);
  }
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
  expect_error(post_query(R"({"section": 6, "regions": ["Thalamus"], "target": {"gene": "Nope"}})"), 404, "no gene \"Nope\"");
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
  expect_error(client().Put("/api/images/3/fit", right, fit, "application/json"), 400, "needs 162 (81 points)");
  expect_error(client().Put("/api/images/99/fit", right, fit, "application/json"), 404, "no image 99");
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

TEST_F(ServerFixture, GenesByPrefix) {
  const json genes = get_json("/api/genes?prefix=n");
  ASSERT_FALSE(genes.is_null());
  ASSERT_EQ(genes.size(), 2u);
  EXPECT_EQ(genes[0]["name"], "Neurod6");
  EXPECT_EQ(genes[1]["name"], "Npy");
  EXPECT_EQ(body_of(client().Get("/api/genes?prefix=N&limit=1")).size(), 1u);
  EXPECT_EQ(body_of(client().Get("/api/genes?prefix=xyz")).size(), 0u);
  expect_error(client().Get("/api/genes?prefix=" + std::string(201, 'a')), 400, "longer than 200");
}

TEST_F(ServerFixture, ExpressionMapAveragesTheFinestLevel) {
  // Npy is high where x < 5.5 and y < 1.5 cells inside the thalamus (x >= 4, y < 4).
  const json map = get_json("/api/genes/Npy/expression?section=6&level=0");
  ASSERT_FALSE(map.is_null());
  ASSERT_EQ(map["average"].size(), 64u);
  EXPECT_DOUBLE_EQ(map["average"][4].get<double>(), 3.0);    // x in [4, 5], y in [0, 1]: all high
  EXPECT_DOUBLE_EQ(map["average"][5].get<double>(), 1.5);    // half of it
  EXPECT_DOUBLE_EQ(map["average"][12].get<double>(), 1.5);   // y in [1, 2]: half
  EXPECT_DOUBLE_EQ(map["average"][13].get<double>(), 0.75);  // a quarter
  EXPECT_DOUBLE_EQ(map["average"][3].get<double>(), 0.0);    // hypothalamus
  EXPECT_EQ(map["cells"][0], 4 * 1024);
  EXPECT_EQ(body_of(client().Get("/api/genes/Npy/expression?section=6&level=2"))["average"].size(), 1024u);
}

TEST_F(ServerFixture, ImagesAndTheirOverlay) {
  const json images = get_json("/api/images?gene=Zic1");
  ASSERT_FALSE(images.is_null());
  ASSERT_EQ(images.size(), 1u);
  EXPECT_EQ(images[0]["status"], "flagged");
  EXPECT_EQ(images[0]["flags"].size(), 1u);
  const int id = images[0]["id"];
  EXPECT_EQ(get_json(fmt::format("/api/images/{}", id))["gene"], "Zic1");

  const auto r = client().Get(fmt::format("/api/images/{}/overlay.png", id));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
  const cv::Mat png = cv::imdecode(std::vector<unsigned char>(r->body.begin(), r->body.end()), cv::IMREAD_COLOR);
  ASSERT_EQ(png.cols, test::FakeBackend::kImageSize);
  // The outer boundary (green) runs along the fitted square's edges: x = 10 px and 410 px.
  const cv::Vec3b left = png.at<cv::Vec3b>(200, 10), inside = png.at<cv::Vec3b>(200, 100);
  EXPECT_GT(left[1], 150);
  EXPECT_LT(left[0], 100);
  EXPECT_EQ(inside[0], inside[1]);  // grey away from every line

  const json fit = body_of(client().Get(fmt::format("/api/images/{}/fit", id)));
  ASSERT_EQ(fit["control_points"].size(), 162u);
  EXPECT_DOUBLE_EQ(fit["control_points"][0].get<double>(), 10.0);   // atlas (0, 0) -> pixel (10, 410)
  EXPECT_DOUBLE_EQ(fit["control_points"][1].get<double>(), 410.0);
}

TEST_F(ServerFixture, SavingACorrectedFitRecounts) {
  const json fit = body_of(client().Get("/api/images/2/fit"));
  const std::int64_t before = body_of(client().Get("/api/images/2"))["cells"];
  httplib::Headers token = {{"Authorization", std::string("Bearer ") + kToken}};
  // Move the bottom-right corner (vertex 8, pixel (410, 410)) outward: more cells inside.
  json moved = fit["control_points"];
  moved[16] = 418.0;
  moved[17] = 418.0;
  auto r = client().Put("/api/images/2/fit", token, json({{"control_points", moved}}).dump(), "application/json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_GT(body_of(r)["cells"].get<std::int64_t>(), before);
  EXPECT_EQ(body_of(client().Get("/api/images/2/fit"))["control_points"][16], 418.0);

  json folded = fit["control_points"];
  folded[2 * 10] = 300.0;  // vertex 10 (column 1, row 1) pulled far right, past its neighbours: quads turn over
  expect_error(client().Put("/api/images/2/fit", token, json({{"control_points", folded}}).dump(), "application/json"), 400, "folds");
  json outside = fit["control_points"];
  outside[0] = -5.0;
  expect_error(client().Put("/api/images/2/fit", token, json({{"control_points", outside}}).dump(), "application/json"), 400, "outside the 420 x 420 image");
  json not_number = fit["control_points"];
  not_number[3] = "x";
  expect_error(client().Put("/api/images/2/fit", token, json({{"control_points", not_number}}).dump(), "application/json"), 400, "control_points[3] is not a finite number");
}

// The paper's figure 12: a hot spot painted in the lower-left corner of the thalamus.
TEST_F(ServerFixture, PaintedHotSpotFindsNpy) {
  const json mesh = body_of(client().Get("/api/sections/6/mesh?level=3"));
  json painted = json::array();
  for (std::size_t q = 0; q < mesh["quad_regions"].size(); ++q) {
    double x = 0, y = 0;
    for (int c = 0; c < 4; ++c) {
      const int v = mesh["quads"][4 * q + c];
      x += mesh["vertices"][2 * v].get<double>() / 4 / test::kTestCellUm;
      y += mesh["vertices"][2 * v + 1].get<double>() / 4 / test::kTestCellUm;
    }
    if (mesh["quad_regions"][q] == 1 && x < 5.5 && y < 1.5) painted.push_back({q, "high"});
  }
  ASSERT_EQ(painted.size(), 144u);  // 1.5 x 1.5 cells at 8 x 8 level-3 quads per cell
  const json query = {{"section", 6}, {"regions", {"Thalamus"}}, {"target", {{"paint", {{"level", 3}, {"quads", painted}}}}}, {"top", 3}};
  auto r = post_query(query.dump());
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json results = body_of(r)["results"];
  ASSERT_EQ(results.size(), 3u);
  EXPECT_EQ(results[0]["gene"], "Npy");
  EXPECT_EQ(results[0]["error"], 0.0);
  // Then Neurod6, not expressed in the thalamus: it misses the hot spot's 2304 level-5
  // quads by 3 levels (Zic1, the same, is left out: its only image is flagged); then Epha4,
  // low (1) there: 2 levels off on the hot spot and 1 on the other 14080 thalamus quads.
  EXPECT_EQ(results[1]["gene"], "Neurod6");
  EXPECT_EQ(results[1]["error"], 3.0 * 2304);
  EXPECT_EQ(results[2]["gene"], "Epha4");
  EXPECT_EQ(results[2]["error"], 2.0 * 2304 + 14080);
}

// The paper's figure 13: genes similar to Neurod6 over the cortex; Neurod6 left out.
TEST_F(ServerFixture, SimilarToNeurod6FindsEpha4) {
  auto r = post_query(R"({"section": 6, "regions": ["Isocortex"], "target": {"gene": "neurod6"}, "norm": "l1", "top": 10})");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  const json results = body_of(r)["results"];
  ASSERT_EQ(results.size(), 4u);  // six genes less Neurod6 and the flagged Zic1
  EXPECT_EQ(results[0]["gene"], "Epha4");
  EXPECT_EQ(results[0]["error"], 2.0 * 2048);  // they differ where 6.75 < y < 7 cells: 2 x 8 cells^2
  EXPECT_EQ(results[1]["gene"], "Calb1");
  EXPECT_EQ(results[1]["error"], 8192.0 + 24576.0);
  for (const json& m : results) EXPECT_NE(m["gene"], "Neurod6");
  for (std::size_t i = 1; i < results.size(); ++i) EXPECT_LE(results[i - 1]["error"], results[i]["error"]);
  r = post_query(R"({"section": 6, "regions": ["TH"], "target": "high", "norm": "chi2", "top": 1})");
  EXPECT_EQ(body_of(r)["results"][0]["gene"], "Gad1");
  EXPECT_EQ(body_of(r)["results"][0]["error"], 0.0);
}

TEST(NoDatabase, DataEndpointsAnswer503AfterValidation) {
  const RunningServer server({});
  httplib::Client c = server.client();
  EXPECT_EQ(json::parse(c.Get("/api/health")->body)["database"], false);
  for (const char* path : {"/api/genes?prefix=a", "/api/genes/Npy/expression?section=6", "/api/images", "/api/images/1",
                           "/api/images/1/overlay.png", "/api/images/1/fit"}) {
    const auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 503) << path;
    EXPECT_NE(r->body.find("no expression database"), std::string::npos) << path;
  }
  EXPECT_EQ(c.Get("/api/genes/Npy/expression?section=7")->status, 404);  // validated first
  const auto q = c.Post("/api/query", R"({"section": 6, "regions": ["TH"], "target": "high"})", "application/json");
  EXPECT_EQ(q->status, 503);
}

TEST(ReadOnlyServer, RefusesWrites) {
  const RunningServer server({}, std::make_shared<test::FakeBackend>());
  httplib::Client c = server.client();
  const auto r = c.Put("/api/images/3/fit", {{"Authorization", "Bearer "}}, "{}", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_NE(r->body.find("read-only"), std::string::npos);
}

TEST(MeshLimit, LevelsBeyondTheQuadBudgetAre400) {
  ServerOptions options;
  options.max_mesh_quads = 5000;  // 64 level-0 quads: level 3 has 4096, level 4 16384
  const RunningServer server(options);
  httplib::Client c = server.client();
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
}

// Issue 19: 40 connections sending a header line a second left every other client, even
// /api/health, unanswered for 30 s. Slow clients now wait in the gate, not in a thread.
TEST(HostileClients, SlowClientsDoNotStarveOthers) {
  const RunningServer server({}, std::make_shared<test::FakeBackend>());
  std::vector<std::unique_ptr<RawClient>> slow;
  for (int i = 0; i < 40; ++i) {
    slow.push_back(std::make_unique<RawClient>(server.port(), "127.0.0.2"));
    slow.back()->send("GET /api/health HTTP/1.1\r\nHost: x\r\n");
  }
  // One address holds at most 32 connections: the other 8 are told so at once.
  int refused = 0;
  for (const auto& c : slow) {
    const std::string answer = c->receive(0.05);
    if (!answer.empty()) {
      EXPECT_EQ(status_of(answer), 503) << answer;
      EXPECT_NE(answer.find("127.0.0.2 has 32 connections open"), std::string::npos) << answer;
      ++refused;
    }
  }
  EXPECT_EQ(refused, 8);
  // Every slow client keeps sending a header line every 50 ms while others are answered.
  std::atomic<bool> done{false};
  std::thread trickle([&] {
    while (!done) {
      for (const auto& c : slow) c->send("X-Slow: 1\r\n");
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  httplib::Client c = server.client();
  c.set_read_timeout(2, 0);
  for (int i = 0; i < 20; ++i) {
    const auto r = c.Get("/api/health");
    ASSERT_TRUE(r) << "health request " << i << " unanswered while slow clients trickle";
    EXPECT_EQ(r->status, 200);
  }
  done = true;
  trickle.join();
  int answered = 0;
  for (const auto& c : slow) {
    c->send("Connection: close\r\n\r\n");  // the slow requests end at last: they are answered too
    answered += status_of(c->receive(2.0)) == 200;
  }
  EXPECT_EQ(answered, 32);
}

TEST(HostileClients, ARequestThatIsLateGets408AndLongHeadsAreRefusedAtOnce) {
  ServerOptions options;
  options.request_timeout_s = 0.3;
  const RunningServer server(options);
  const RawClient late(server.port());
  late.send("GET /api/health HTTP/1.1\r\n");
  const std::string answer = late.receive(3.0);
  EXPECT_EQ(status_of(answer), 408) << answer;
  EXPECT_NE(body_of_raw(answer).find("did not arrive whole within 0.3 s"), std::string::npos) << answer;
  // Over-long request lines and heads were refused only after 5 s: now as soon as the
  // limit is passed (the connection stays open from the client's side).
  const RawClient uri(server.port());
  uri.send("GET /" + std::string(9000, 'a'));
  EXPECT_EQ(status_of(uri.receive(0.25)), 414);
  const RawClient head(server.port());
  head.send("GET / HTTP/1.1\r\nX-Big: " + std::string(17000, 'b'));
  EXPECT_EQ(status_of(head.receive(0.25)), 431);
}

TEST(HostileClients, MalformedLengthsAndChunkedBodiesAreAnswered) {
  const RunningServer server({}, std::make_shared<test::FakeBackend>());
  const RawClient minus(server.port());
  minus.send("POST /api/query HTTP/1.1\r\nContent-Length: -5\r\n\r\n");  // got no answer at all
  const std::string answer = minus.receive(2.0);
  EXPECT_EQ(status_of(answer), 400) << answer;
  EXPECT_EQ(json::parse(body_of_raw(answer))["error"], "Content-Length \"-5\" is not a number of bytes");
  const RawClient chunked(server.port());
  chunked.send("POST /api/query HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n5\r\n{}\r\n");
  EXPECT_EQ(status_of(chunked.receive(2.0)), 411);
}

TEST(HostileClients, OneAddressMayHoldOnlySoManyConnections) {
  ServerOptions options;
  options.max_connections_per_address = 2;
  const RunningServer server(options);
  const RawClient first(server.port(), "127.0.0.3"), second(server.port(), "127.0.0.3"),
      third(server.port(), "127.0.0.3");
  EXPECT_EQ(status_of(third.receive(1.0)), 503);
  EXPECT_TRUE(first.receive(0.05).empty());
  const auto r = server.client().Get("/api/health");  // another address: answered
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

TEST(HostileClients, KeptAliveAndPipelinedRequestsAreAllAnswered) {
  const RunningServer server({});
  httplib::Client c = server.client();
  c.set_keep_alive(true);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(c.Get("/api/health")->status, 200);
  const RawClient pipelined(server.port());
  pipelined.send("GET /api/health HTTP/1.1\r\nHost: x\r\n\r\nGET /api/sections HTTP/1.1\r\nHost: x\r\n"
                 "Connection: close\r\n\r\n");
  const std::string both = pipelined.receive(2.0);
  EXPECT_EQ(status_of(both), 200);
  EXPECT_NE(both.find("HTTP/1.1 200", 12), std::string::npos) << both;
  EXPECT_NE(both.find("\"section\":11"), std::string::npos) << both;
}

// A second `serve --port P` started without error and took half the requests.
TEST(HostileClients, ASecondServerOnTheSamePortFails) {
  const RunningServer first({});
  ServerOptions options;
  options.port = first.port();
  Server second(test::server_test_atlases(), options);
  EXPECT_THAT([&] { second.bind(); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr(fmt::format("cannot listen on 127.0.0.1:{}", first.port()))));
}

TEST_F(ServerFixture, NumbersBeyondTheDoubleRangeAndOverlongPathsAre400) {
  // "top": 1e999 and the same in a fit were 500s.
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": "high", "top": 1e999})"), 400, "not valid JSON");
  httplib::Headers token = {{"Authorization", std::string("Bearer ") + kToken}};
  expect_error(client().Put("/api/images/2/fit", token, R"({"control_points": [1e999]})", "application/json"), 400,
               "not valid JSON");
  expect_error(post_query(R"({"section": 6, "regions": ["TH"], "target": "high", "top": 18446744073709551615})"), 400,
               "is outside");
  expect_error(client().Get("/%c0%ae%c0%ae/%c0%ae%c0%ae/etc/passwd"), 400, "not UTF-8");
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
