#pragma once
// The JSON form of a query's paint (docs/http_api.md), read by POST /api/query and by
// `geneatlas query --paint FILE --target paint:FILE`:
//
//   painted region:  {"level": 3, "quads": [130, 131]}
//   painted target:  {"level": 3, "quads": [[130, "high"], [131, "low"]], "background": "none"}
//
// Every reader throws geneatlas::Error whose message starts with `where` (the object's
// name in the request, e.g. "region_paint" or "target.paint") and says what was wrong.
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/query/query.h"

namespace geneatlas::query {

// A section's quad counts by level (index = level, 0..max level), to check levels and quad
// ids while reading. Without bounds only the form is checked; run_query checks the ranges.
struct PaintBounds {
  std::vector<std::int64_t> quads_per_level;
};

// Quads sorted, none twice, at least one.
QuadSet painted_region_from_json(const nlohmann::json& object, const std::string& where,
                                 const std::optional<PaintBounds>& bounds = {});

// One stroke per painted level (none, low, medium, high), its quads sorted; a quad in two
// strokes and a target without quads are refused.
PaintedTarget painted_target_from_json(const nlohmann::json& object, const std::string& where,
                                       const std::optional<PaintBounds>& bounds = {});

// "high", "medium", "low" or "none", exactly.
Level level_from_json(const nlohmann::json& value, const std::string& where);

// Field readers for request objects, with the same messages.
namespace json_fields {

// The value under `key`; "WHERE: missing "KEY"" when absent.
const nlohmann::json& require(const nlohmann::json& object, const char* key, const std::string& where);
// An integer in the int range.
int integer(const nlohmann::json& value, const std::string& where);
std::string string(const nlohmann::json& value, const std::string& where);
// Throws unless `object` is a JSON object whose keys are all `known`.
void check_keys(const nlohmann::json& object, std::initializer_list<const char*> known, const std::string& where);

}  // namespace json_fields
}  // namespace geneatlas::query
