#include "geneatlas/server/query_request.h"

#include <algorithm>
#include <set>

#include <fmt/format.h>

#include "geneatlas/server/http_error.h"

namespace geneatlas::server {
namespace {

using nlohmann::json;

const json& require(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end()) throw bad_request(fmt::format("{}: missing \"{}\"", where, key));
  return *it;
}

int integer(const json& value, const std::string& where) {
  if (!value.is_number_integer()) throw bad_request(fmt::format("{} must be an integer, not {}", where, value.dump().substr(0, 40)));
  const auto v = value.get<std::int64_t>();
  if (v < INT32_MIN || v > INT32_MAX) throw bad_request(fmt::format("{} = {} is out of range", where, v));
  return static_cast<int>(v);
}

std::string string(const json& value, const std::string& where) {
  if (!value.is_string()) throw bad_request(fmt::format("{} must be a string", where));
  return value.get<std::string>();
}

void check_keys(const json& object, std::initializer_list<const char*> known, const std::string& where) {
  if (!object.is_object()) throw bad_request(fmt::format("{} must be a JSON object", where));
  for (const auto& [key, value] : object.items())
    if (std::none_of(known.begin(), known.end(), [&](const char* k) { return key == k; }))
      throw bad_request(fmt::format("{}: unknown key \"{}\"", where, key.substr(0, 40)));
}

int paint_level(const json& object, const SectionView& section, const std::string& where) {
  const int level = integer(require(object, "level", where), where + ".level");
  if (level < 0 || level > section.max_level())
    throw bad_request(fmt::format("{}.level {} is outside [0, {}]", where, level, section.max_level()));
  return level;
}

int quad_id(const json& value, int num_quads, const std::string& where) {
  const int q = integer(value, where);
  if (q < 0 || q >= num_quads) throw bad_request(fmt::format("{} = {} is not a quad id in [0, {})", where, q, num_quads));
  return q;
}

QuadSet parse_quad_set(const json& object, const SectionView& section) {
  const std::string where = "region_paint";
  check_keys(object, {"level", "quads"}, where);
  QuadSet set;
  set.level = paint_level(object, section, where);
  const json& quads = require(object, "quads", where);
  if (!quads.is_array()) throw bad_request("region_paint.quads must be an array of quad ids");
  const int n = section.num_quads(set.level);
  if (quads.size() > static_cast<std::size_t>(n)) throw bad_request(fmt::format("region_paint has more than the {} quads of level {}", n, set.level));
  for (std::size_t i = 0; i < quads.size(); ++i) set.quads.push_back(quad_id(quads[i], n, fmt::format("region_paint.quads[{}]", i)));
  std::sort(set.quads.begin(), set.quads.end());
  if (std::adjacent_find(set.quads.begin(), set.quads.end()) != set.quads.end())
    throw bad_request("region_paint.quads lists a quad twice");
  if (set.quads.empty()) throw bad_request("region_paint.quads is empty: paint at least one quad");
  return set;
}

PaintedTarget parse_painted_target(const json& object, const SectionView& section) {
  const std::string where = "target.paint";
  check_keys(object, {"level", "quads", "background"}, where);
  PaintedTarget paint;
  paint.level = paint_level(object, section, where);
  if (auto it = object.find("background"); it != object.end())
    paint.background = expression_level_value(string(*it, where + ".background"), where + ".background");
  const json& quads = require(object, "quads", where);
  if (!quads.is_array()) throw bad_request("target.paint.quads must be an array of [quad, level] pairs");
  const int n = section.num_quads(paint.level);
  if (quads.size() > static_cast<std::size_t>(n)) throw bad_request(fmt::format("target.paint has more than the {} quads of level {}", n, paint.level));
  std::vector<std::pair<int, int>> pairs;
  for (std::size_t i = 0; i < quads.size(); ++i) {
    const std::string item = fmt::format("target.paint.quads[{}]", i);
    if (!quads[i].is_array() || quads[i].size() != 2) throw bad_request(item + " must be a [quad, level] pair");
    pairs.emplace_back(quad_id(quads[i][0], n, item + "[0]"), expression_level_value(string(quads[i][1], item + "[1]"), item + "[1]"));
  }
  std::sort(pairs.begin(), pairs.end());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    if (i > 0 && pairs[i].first == pairs[i - 1].first) throw bad_request(fmt::format("target.paint.quads lists quad {} twice", pairs[i].first));
    paint.quads.push_back(pairs[i].first);
    paint.values.push_back(pairs[i].second);
  }
  if (paint.quads.empty()) throw bad_request("target.paint.quads is empty: paint at least one quad");
  return paint;
}

void parse_target(const json& target, const SectionView& section, QueryRequest& request) {
  if (target.is_string()) {
    request.target = QueryRequest::Target::uniform;
    request.uniform_value = expression_level_value(target.get<std::string>(), "target");
    return;
  }
  check_keys(target, {"gene", "paint"}, "target");
  if (target.size() != 1) throw bad_request("target must have exactly one of \"gene\" and \"paint\"");
  if (auto it = target.find("gene"); it != target.end()) {
    request.target = QueryRequest::Target::gene;
    request.gene = string(*it, "target.gene");
    if (request.gene.empty() || request.gene.size() > 200) throw bad_request("target.gene must be a gene name of 1 to 200 characters");
    return;
  }
  request.target = QueryRequest::Target::paint;
  request.paint = parse_painted_target(target["paint"], section);
}

}  // namespace

int expression_level_value(const std::string& name, const std::string& where) {
  static constexpr std::pair<std::string_view, int> kLevels[] = {{"high", 3}, {"medium", 2}, {"low", 1}, {"none", 0}};
  for (const auto& [level, value] : kLevels)
    if (name == level) return value;
  throw bad_request(fmt::format("{}: \"{}\" is not an expression level (high, medium, low, none)", where, name.substr(0, 40)));
}

QueryRequest parse_query_request(const json& body, const SectionViews& sections, const QueryLimits& limits) {
  check_keys(body, {"section", "regions", "region_paint", "target", "norm", "top", "exhaustive"}, "query");
  QueryRequest request;
  const SectionView& section = sections.at(integer(require(body, "section", "query"), "section"));
  request.section = section.atlas().section;

  if (auto it = body.find("regions"); it != body.end()) {
    if (!it->is_array()) throw bad_request("regions must be an array of region names");
    std::set<int> ids;
    for (std::size_t i = 0; i < it->size(); ++i) {
      const std::string name = string((*it)[i], fmt::format("regions[{}]", i));
      const atlas::Region* region = section.atlas().find_region(name);
      if (!region) throw not_found(fmt::format("section {} has no region \"{}\"", request.section, name.substr(0, 80)));
      ids.insert(region->id);
    }
    request.region_ids.assign(ids.begin(), ids.end());
  }
  if (auto it = body.find("region_paint"); it != body.end()) request.region_paint = parse_quad_set(*it, section);
  if (request.region_ids.empty() && !request.region_paint)
    throw bad_request("query selects no quads: give \"regions\", \"region_paint\" or both");

  parse_target(require(body, "target", "query"), section, request);
  if (auto it = body.find("norm"); it != body.end()) {
    request.norm = string(*it, "norm");
    if (request.norm != "l1" && request.norm != "chi2") throw bad_request(fmt::format("norm \"{}\" is not l1 or chi2", request.norm.substr(0, 40)));
  }
  if (auto it = body.find("top"); it != body.end()) {
    request.top = integer(*it, "top");
    if (request.top < 1 || request.top > limits.max_top) throw bad_request(fmt::format("top {} is outside [1, {}]", request.top, limits.max_top));
  }
  if (auto it = body.find("exhaustive"); it != body.end()) {
    if (!it->is_boolean()) throw bad_request("exhaustive must be true or false");
    request.exhaustive = it->get<bool>();
  }
  return request;
}

}  // namespace geneatlas::server
