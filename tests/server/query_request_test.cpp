#include "geneatlas/server/query_request.h"

#include <gtest/gtest.h>

#include "geneatlas/server/http_error.h"
#include "server/test_atlas.h"

namespace geneatlas::server {
namespace {

using nlohmann::json;

class QueryRequestTest : public ::testing::Test {
 protected:
  SectionViews sections{test::server_test_atlases(), 5, 100000};
  // The 400/404 message, or "" when the body is accepted.
  std::string message_of(const std::string& body) {
    try {
      parse_query_request(json::parse(body), sections);
    } catch (const HttpError& e) {
      return e.what();
    }
    return "";
  }
  int status_of(const json& body) {
    try {
      parse_query_request(body, sections);
    } catch (const HttpError& e) {
      return e.status();
    }
    return 200;
  }
};

TEST_F(QueryRequestTest, RegionsByAnyNameBecomeUniqueIds) {
  const QueryRequest q = parse_query_request(
      json::parse(R"({"section": 6, "regions": ["VPM", "Thalamus", "ctx"], "target": "medium", "norm": "chi2", "top": 3, "exhaustive": true})"),
      sections);
  EXPECT_EQ(q.section, 6);
  EXPECT_EQ(q.region_ids, (std::vector<int>{1, 2}));
  EXPECT_EQ(q.target, QueryRequest::Target::uniform);
  EXPECT_EQ(q.uniform_level, query::Level::medium);
  EXPECT_EQ(q.norm, "chi2");
  EXPECT_EQ(q.top, 3);
  EXPECT_TRUE(q.exhaustive);
}

TEST_F(QueryRequestTest, PaintedTargetIsSortedWithItsValues) {
  const QueryRequest q = parse_query_request(
      json::parse(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 2, "quads": [[40, "high"], [7, "low"], [12, "none"]], "background": "medium"}}})"),
      sections);
  EXPECT_EQ(q.target, QueryRequest::Target::paint);
  // One stroke per painted level, none .. high.
  ASSERT_EQ(q.paint.strokes.size(), 3u);
  const std::pair<std::vector<std::int64_t>, query::Level> expected[] = {
      {{12}, query::Level::none}, {{7}, query::Level::low}, {{40}, query::Level::high}};
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(q.paint.strokes[i].quads.level, 2);
    EXPECT_EQ(q.paint.strokes[i].quads.quads, expected[i].first);
    EXPECT_EQ(q.paint.strokes[i].level, expected[i].second);
  }
  EXPECT_EQ(q.paint.background, query::Level::medium);
  EXPECT_EQ(q.norm, "l1");
  EXPECT_EQ(q.top, 10);
}

TEST_F(QueryRequestTest, GeneTargetAndRegionPaint) {
  const QueryRequest q = parse_query_request(
      json::parse(R"({"section": 11, "region_paint": {"level": 1, "quads": [5, 2, 95]}, "target": {"gene": "Neurod6"}})"), sections);
  EXPECT_EQ(q.target, QueryRequest::Target::gene);
  EXPECT_EQ(q.gene, "Neurod6");
  ASSERT_TRUE(q.region_paint);
  EXPECT_EQ(q.region_paint->quads, (std::vector<std::int64_t>{2, 5, 95}));  // level 1 of 24 quads: 96
  EXPECT_TRUE(q.region_ids.empty());
}

TEST_F(QueryRequestTest, HostileBodies) {
  EXPECT_EQ(status_of(json::parse(R"({"section": 11, "region_paint": {"level": 1, "quads": [96]}, "target": "high"})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": {"gene": "A", "paint": {}}})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": {"gene": ""}})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": "TH", "target": "high"})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": "high", "top": 1001})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": "high", "top": 4294967297})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": "high", "exhaustive": 1})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 1, "quads": [[1, "high"], [1, "low"]]}}})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 1, "quads": [[1]]}}})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 1, "quads": [[1.5, "high"]]}}})")), 400);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["Nowhere"], "target": "high"})")), 404);
  EXPECT_EQ(status_of(json::parse(R"({"section": 12, "regions": ["TH"], "target": "high"})")), 404);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"]})")), 400);
}

TEST_F(QueryRequestTest, PaintErrorsNameTheFieldAndWhatIsWrong) {
  EXPECT_EQ(message_of(R"({"section": 11, "region_paint": {"level": 1, "quads": [5, 96]}, "target": "high"})"),
            "region_paint.quads[1] = 96 is not a quad id in [0, 96)");
  EXPECT_EQ(message_of(R"({"section": 11, "region_paint": {"quads": [5]}, "target": "high"})"),
            "region_paint: missing \"level\"");
  EXPECT_EQ(message_of(R"({"section": 11, "region_paint": {"level": 9, "quads": [5]}, "target": "high"})"),
            "region_paint.level 9 is outside [0, 5]");
  EXPECT_EQ(message_of(R"({"section": 11, "region_paint": {"level": 1, "quads": []}, "target": "high"})"),
            "region_paint.quads is empty: paint at least one quad");
  EXPECT_EQ(message_of(R"({"section": 11, "region_paint": {"level": 1, "quads": [3, 3]}, "target": "high"})"),
            "region_paint.quads lists a quad twice");
  EXPECT_EQ(message_of(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 1, "quads": [[1, "high"], [1, "low"]]}}})"),
            "target.paint.quads lists quad 1 twice");
  EXPECT_EQ(message_of(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 1, "quads": [[1, "HIGH"]]}}})"),
            "target.paint.quads[0][1]: \"HIGH\" is not an expression level (high, medium, low, none)");
  EXPECT_EQ(message_of(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 1, "quads": [3]}}})"),
            "target.paint.quads[0] must be a [quad, level] pair");
  EXPECT_EQ(message_of(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 1, "quads": [[1, "low"]], "colour": 1}}})"),
            "target.paint: unknown key \"colour\"");
  EXPECT_EQ(message_of(R"({"section": 6, "regions": ["TH"], "target": "hot"})"),
            "target: \"hot\" is not an expression level (high, medium, low, none)");
  EXPECT_EQ(message_of(R"({"section": 6, "regions": ["TH"], "target": "high", "level": 6})"), "level 6 is outside [0, 5]");
}

TEST_F(QueryRequestTest, ComparisonLevel) {
  EXPECT_EQ(parse_query_request(json::parse(R"({"section": 6, "regions": ["TH"], "target": "high"})"), sections).level, 5);
  EXPECT_EQ(parse_query_request(json::parse(R"({"section": 6, "regions": ["TH"], "target": "high", "level": 3})"), sections).level, 3);
  EXPECT_EQ(status_of(json::parse(R"({"section": 6, "regions": ["TH"], "target": "high", "level": "3"})")), 400);
}

}  // namespace
}  // namespace geneatlas::server
