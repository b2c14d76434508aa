#include "geneatlas/query/query_json.h"

#include <algorithm>
#include <cstdint>
#include <utility>

#include <fmt/format.h>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"

namespace geneatlas::query {

using nlohmann::json;
using namespace json_fields;

namespace json_fields {

const json& require(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end()) throw Error(fmt::format("{}: missing \"{}\"", where, key));
  return *it;
}

int integer(const json& value, const std::string& where) {
  return static_cast<int>(json_integer(value, INT32_MIN, INT32_MAX, where));
}

std::string string(const json& value, const std::string& where) {
  if (!value.is_string()) throw Error(fmt::format("{} must be a string", where));
  return value.get<std::string>();
}

void check_keys(const json& object, std::initializer_list<const char*> known, const std::string& where) {
  if (!object.is_object()) throw Error(fmt::format("{} must be a JSON object", where));
  for (const auto& item : object.items()) {
    const std::string& key = item.key();  // (clang 14 cannot capture a structured binding)
    if (std::none_of(known.begin(), known.end(), [&](const char* k) { return key == k; }))
      throw Error(fmt::format("{}: unknown key \"{}\"", where, key.substr(0, 40)));
  }
}

}  // namespace json_fields

namespace {

int paint_level(const json& object, const std::optional<PaintBounds>& bounds, const std::string& where) {
  const int level = integer(require(object, "level", where), where + ".level");
  if (bounds) {
    const int max_level = static_cast<int>(bounds->quads_per_level.size()) - 1;
    if (level < 0 || level > max_level)
      throw Error(fmt::format("{}.level {} is outside [0, {}]", where, level, max_level));
  }
  return level;
}

// The "quads" array, no longer than the level has quads.
const json& quads_array(const json& object, int level, const std::optional<PaintBounds>& bounds, const std::string& where,
                        const char* holding) {
  const json& quads = require(object, "quads", where);
  if (!quads.is_array()) throw Error(fmt::format("{}.quads must be an array of {}", where, holding));
  if (bounds && quads.size() > static_cast<std::size_t>(bounds->quads_per_level[level]))
    throw Error(fmt::format("{} has more than the {} quads of level {}", where, bounds->quads_per_level[level], level));
  return quads;
}

std::int64_t quad_id(const json& value, int level, const std::optional<PaintBounds>& bounds, const std::string& where) {
  const int q = integer(value, where);
  if (bounds && (q < 0 || q >= bounds->quads_per_level[level]))
    throw Error(fmt::format("{} = {} is not a quad id in [0, {})", where, q, bounds->quads_per_level[level]));
  return q;
}

void require_some_quads(bool empty, const std::string& where) {
  if (empty) throw Error(fmt::format("{}.quads is empty: paint at least one quad", where));
}

}  // namespace

Level level_from_json(const json& value, const std::string& where) {
  const std::string name = string(value, where);
  for (const Level level : {Level::high, Level::medium, Level::low, Level::none})
    if (name == level_name(level)) return level;
  throw Error(fmt::format("{}: \"{}\" is not an expression level (high, medium, low, none)", where, name.substr(0, 40)));
}

QuadSet painted_region_from_json(const json& object, const std::string& where, const std::optional<PaintBounds>& bounds) {
  check_keys(object, {"level", "quads"}, where);
  QuadSet set;
  set.level = paint_level(object, bounds, where);
  const json& quads = quads_array(object, set.level, bounds, where, "quad ids");
  for (std::size_t i = 0; i < quads.size(); ++i)
    set.quads.push_back(quad_id(quads[i], set.level, bounds, fmt::format("{}.quads[{}]", where, i)));
  std::sort(set.quads.begin(), set.quads.end());
  if (std::adjacent_find(set.quads.begin(), set.quads.end()) != set.quads.end())
    throw Error(fmt::format("{}.quads lists a quad twice", where));
  require_some_quads(set.quads.empty(), where);
  return set;
}

PaintedTarget painted_target_from_json(const json& object, const std::string& where,
                                       const std::optional<PaintBounds>& bounds) {
  check_keys(object, {"level", "quads", "background"}, where);
  PaintedTarget target;
  const int level = paint_level(object, bounds, where);
  if (auto it = object.find("background"); it != object.end()) target.background = level_from_json(*it, where + ".background");
  const json& quads = quads_array(object, level, bounds, where, "[quad, level] pairs");
  std::vector<std::pair<std::int64_t, Level>> pairs;
  for (std::size_t i = 0; i < quads.size(); ++i) {
    const std::string item = fmt::format("{}.quads[{}]", where, i);
    if (!quads[i].is_array() || quads[i].size() != 2) throw Error(item + " must be a [quad, level] pair");
    pairs.emplace_back(quad_id(quads[i][0], level, bounds, item + "[0]"), level_from_json(quads[i][1], item + "[1]"));
  }
  std::sort(pairs.begin(), pairs.end());
  for (std::size_t i = 1; i < pairs.size(); ++i)
    if (pairs[i].first == pairs[i - 1].first)
      throw Error(fmt::format("{}.quads lists quad {} twice", where, pairs[i].first));
  require_some_quads(pairs.empty(), where);
  for (const Level painted : {Level::none, Level::low, Level::medium, Level::high}) {
    PaintStroke stroke{{level, {}}, painted};
    for (const auto& [quad, value] : pairs)
      if (value == painted) stroke.quads.quads.push_back(quad);
    if (!stroke.quads.quads.empty()) target.strokes.push_back(std::move(stroke));
  }
  return target;
}

}  // namespace geneatlas::query
