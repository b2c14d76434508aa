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
  EXPECT_EQ(q.uniform_value, 2);
  EXPECT_EQ(q.norm, "chi2");
  EXPECT_EQ(q.top, 3);
  EXPECT_TRUE(q.exhaustive);
}

TEST_F(QueryRequestTest, PaintedTargetIsSortedWithItsValues) {
  const QueryRequest q = parse_query_request(
      json::parse(R"({"section": 6, "regions": ["TH"], "target": {"paint": {"level": 2, "quads": [[40, "high"], [7, "low"], [12, "none"]], "background": "medium"}}})"),
      sections);
  EXPECT_EQ(q.target, QueryRequest::Target::paint);
  EXPECT_EQ(q.paint.level, 2);
  EXPECT_EQ(q.paint.quads, (std::vector<int>{7, 12, 40}));
  EXPECT_EQ(q.paint.values, (std::vector<int>{1, 0, 3}));
  EXPECT_EQ(q.paint.background, 2);
  EXPECT_EQ(q.norm, "l1");
  EXPECT_EQ(q.top, 10);
}

TEST_F(QueryRequestTest, GeneTargetAndRegionPaint) {
  const QueryRequest q = parse_query_request(
      json::parse(R"({"section": 11, "region_paint": {"level": 1, "quads": [5, 2, 95]}, "target": {"gene": "Neurod6"}})"), sections);
  EXPECT_EQ(q.target, QueryRequest::Target::gene);
  EXPECT_EQ(q.gene, "Neurod6");
  ASSERT_TRUE(q.region_paint);
  EXPECT_EQ(q.region_paint->quads, (std::vector<int>{2, 5, 95}));  // level 1 of 24 quads: 96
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

}  // namespace
}  // namespace geneatlas::server
