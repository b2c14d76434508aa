#include "geneatlas/server/query_request.h"

#include <algorithm>
#include <set>

#include <fmt/format.h>

#include "geneatlas/query/query_json.h"
#include "geneatlas/server/http_error.h"

namespace geneatlas::server {
namespace {

using nlohmann::json;
using namespace query::json_fields;

// The paint limits of a section: its quads at each level 0..max_level.
query::PaintBounds paint_bounds(const SectionView& section) {
  query::PaintBounds bounds;
  for (int level = 0; level <= section.max_level(); ++level) bounds.quads_per_level.push_back(section.num_quads(level));
  return bounds;
}

void parse_target(const json& target, const SectionView& section, QueryRequest& request) {
  if (target.is_string()) {
    request.target = QueryRequest::Target::uniform;
    request.uniform_level = query::level_from_json(target, "target");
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
  request.paint = query::painted_target_from_json(target["paint"], "target.paint", paint_bounds(section));
}

}  // namespace

QueryRequest parse_query_request(const json& body, const SectionViews& sections, const QueryLimits& limits) try {
  check_keys(body, {"section", "regions", "region_paint", "target", "norm", "top", "exhaustive", "level"}, "query");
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
  if (auto it = body.find("region_paint"); it != body.end())
    request.region_paint = query::painted_region_from_json(*it, "region_paint", paint_bounds(section));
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
  if (auto it = body.find("level"); it != body.end()) {
    request.level = integer(*it, "level");
    if (request.level < 0 || request.level > query::kFinestLevel)
      throw bad_request(fmt::format("level {} is outside [0, {}]", request.level, query::kFinestLevel));
  }
  return request;
} catch (const HttpError&) {
  throw;
} catch (const Error& e) {
  throw bad_request(e.what());  // a malformed field, named by the message
}

}  // namespace geneatlas::server
