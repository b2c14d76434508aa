#include "geneatlas/query/query_json.h"

#include <gtest/gtest.h>

#include "geneatlas/core/error.h"

namespace geneatlas::query {
namespace {

using nlohmann::json;

// Two levels: 4 quads at level 0, 16 at level 1.
const PaintBounds kBounds{{4, 16}};

// The message of the error reading `text` as a painted region or target, "" when accepted.
template <typename Paint>
std::string error_of(Paint (*from_json)(const json&, const std::string&, const std::optional<PaintBounds>&),
                     const std::string& where, const std::string& text, const std::optional<PaintBounds>& bounds) {
  try {
    from_json(json::parse(text), where, bounds);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string region_error(const std::string& text, const std::optional<PaintBounds>& bounds = kBounds) {
  return error_of(painted_region_from_json, "region_paint", text, bounds);
}

std::string target_error(const std::string& text, const std::optional<PaintBounds>& bounds = kBounds) {
  return error_of(painted_target_from_json, "target.paint", text, bounds);
}

TEST(QueryJson, PaintedRegionIsSorted) {
  const QuadSet set = painted_region_from_json(json::parse(R"({"level": 1, "quads": [9, 2, 15]})"), "r", kBounds);
  EXPECT_EQ(set.level, 1);
  EXPECT_EQ(set.quads, (std::vector<std::int64_t>{2, 9, 15}));
}

TEST(QueryJson, PaintedTargetHasOneSortedStrokePerLevel) {
  const PaintedTarget target = painted_target_from_json(
      json::parse(R"({"level": 1, "quads": [[9, "high"], [2, "low"], [4, "high"], [0, "none"]], "background": "medium"})"),
      "t");
  EXPECT_EQ(target.background, Level::medium);
  ASSERT_EQ(target.strokes.size(), 3u);
  EXPECT_EQ(target.strokes[0].level, Level::none);
  EXPECT_EQ(target.strokes[0].quads.quads, (std::vector<std::int64_t>{0}));
  EXPECT_EQ(target.strokes[1].level, Level::low);
  EXPECT_EQ(target.strokes[1].quads.quads, (std::vector<std::int64_t>{2}));
  EXPECT_EQ(target.strokes[2].level, Level::high);
  EXPECT_EQ(target.strokes[2].quads.quads, (std::vector<std::int64_t>{4, 9}));
  for (const PaintStroke& s : target.strokes) EXPECT_EQ(s.quads.level, 1);
  // Without "background" the unpainted quads are none.
  EXPECT_EQ(painted_target_from_json(json::parse(R"({"level": 0, "quads": [[1, "low"]]})"), "t").background, Level::none);
}

TEST(QueryJson, MalformedRegionsAreNamed) {
  EXPECT_EQ(region_error(R"([1, 2])"), "region_paint must be a JSON object");
  EXPECT_EQ(region_error(R"({"level": 1, "quads": [1], "extra": 0})"), "region_paint: unknown key \"extra\"");
  EXPECT_EQ(region_error(R"({"quads": [1]})"), "region_paint: missing \"level\"");
  EXPECT_EQ(region_error(R"({"level": "1", "quads": [1]})"), "region_paint.level must be an integer, not \"1\"");
  EXPECT_EQ(region_error(R"({"level": 1})"), "region_paint: missing \"quads\"");
  EXPECT_EQ(region_error(R"({"level": 1, "quads": 3})"), "region_paint.quads must be an array of quad ids");
  EXPECT_EQ(region_error(R"({"level": 1, "quads": [1, 2.5]})"), "region_paint.quads[1] must be an integer, not 2.5");
  EXPECT_EQ(region_error(R"({"level": 1, "quads": [1, 4294967297]})"),
            "region_paint.quads[1] = 4294967297 is outside [-2147483648, 2147483647]");
  // 2^64 - 1 is an unsigned JSON integer: read as int64 it would be -1.
  EXPECT_EQ(region_error(R"({"level": 1, "quads": [1, 18446744073709551615]})"),
            "region_paint.quads[1] = 18446744073709551615 is outside [-2147483648, 2147483647]");
  EXPECT_EQ(region_error(R"({"level": 1, "quads": [7, 1, 7]})"), "region_paint.quads lists a quad twice");
  EXPECT_EQ(region_error(R"({"level": 1, "quads": []})"), "region_paint.quads is empty: paint at least one quad");
}

TEST(QueryJson, BoundsAreCheckedOnlyWhenGiven) {
  EXPECT_EQ(region_error(R"({"level": 2, "quads": [1]})"), "region_paint.level 2 is outside [0, 1]");
  EXPECT_EQ(region_error(R"({"level": -1, "quads": [1]})"), "region_paint.level -1 is outside [0, 1]");
  EXPECT_EQ(region_error(R"({"level": 0, "quads": [1, 4]})"), "region_paint.quads[1] = 4 is not a quad id in [0, 4)");
  EXPECT_EQ(region_error(R"({"level": 0, "quads": [-1]})"), "region_paint.quads[0] = -1 is not a quad id in [0, 4)");
  EXPECT_EQ(region_error(R"({"level": 0, "quads": [0, 1, 2, 3, 0]})"), "region_paint has more than the 4 quads of level 0");
  // Without bounds (the CLI's paint files) the engine checks the ranges.
  EXPECT_EQ(region_error(R"({"level": 2, "quads": [1]})", std::nullopt), "");
  EXPECT_EQ(region_error(R"({"level": 0, "quads": [1, 4]})", std::nullopt), "");
  EXPECT_EQ(target_error(R"({"level": 0, "quads": [[9, "low"]]})", std::nullopt), "");
  EXPECT_EQ(target_error(R"({"level": 0, "quads": [[9, "low"]]})"), "target.paint.quads[0][0] = 9 is not a quad id in [0, 4)");
}

TEST(QueryJson, MalformedTargetsAreNamed) {
  EXPECT_EQ(target_error(R"("high")"), "target.paint must be a JSON object");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": [1]})"), "target.paint.quads[0] must be a [quad, level] pair");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": [[1, "high", 2]]})"), "target.paint.quads[0] must be a [quad, level] pair");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": {"1": "high"}})"),
            "target.paint.quads must be an array of [quad, level] pairs");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": [[1, 3]]})"), "target.paint.quads[0][1] must be a string");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": [[1, "High"]]})"),
            "target.paint.quads[0][1]: \"High\" is not an expression level (high, medium, low, none)");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": [[1, "high"]], "background": "grey"})"),
            "target.paint.background: \"grey\" is not an expression level (high, medium, low, none)");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": [[3, "high"], [3, "high"]]})"), "target.paint.quads lists quad 3 twice");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": []})"), "target.paint.quads is empty: paint at least one quad");
  EXPECT_EQ(target_error(R"({"level": 1, "quads": [[1, "low"]], "strokes": []})"), "target.paint: unknown key \"strokes\"");
}

TEST(QueryJson, LevelsByExactName) {
  EXPECT_EQ(level_from_json("high", "x"), Level::high);
  EXPECT_EQ(level_from_json("medium", "x"), Level::medium);
  EXPECT_EQ(level_from_json("low", "x"), Level::low);
  EXPECT_EQ(level_from_json("none", "x"), Level::none);
  EXPECT_THROW(level_from_json("NONE", "x"), Error);
  EXPECT_THROW(level_from_json(3, "x"), Error);
}

}  // namespace
}  // namespace geneatlas::query
