#include "geneatlas/query/query_arguments.h"

#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"
#include "geneatlas/query/query_json.h"

namespace geneatlas::query {
namespace {

// A paint file holds one object of the HTTP API's query body (docs/http_api.md), read by
// the same parser: `name` is its name there, errors name the file and the field.
template <typename Paint>
Paint read_paint_file(const std::string& path, const std::string& name,
                      Paint (*from_json)(const nlohmann::json&, const std::string&, const std::optional<PaintBounds>&)) {
  const nlohmann::json json = read_json_file(path);
  try {
    return from_json(json, name, std::nullopt);
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path, e.what()));
  }
}

}  // namespace

QuadSet read_region_paint_file(const std::string& path) {
  return read_paint_file(path, "region_paint", painted_region_from_json);
}

Target parse_target(const std::string& text) {
  if (text.rfind("gene:", 0) == 0) return GeneTarget{text.substr(5)};
  if (text.rfind("paint:", 0) == 0) return read_paint_file(text.substr(6), "target.paint", painted_target_from_json);
  return UniformTarget{parse_level(text)};
}

Norm parse_norm(const std::string& text) {
  if (text == "l1") return Norm::l1;
  if (text == "chi2") return Norm::chi2;
  throw Error(fmt::format("unknown norm \"{}\": use l1 or chi2", text));
}

Query make_query(const QueryArguments& args) {
  Query q;
  q.section = args.section;
  q.regions = args.regions;
  if (!args.paint.empty()) q.painted.push_back(read_region_paint_file(args.paint));
  if (args.paint_object) q.painted.push_back(painted_region_from_json(*args.paint_object, "region_paint"));
  if (q.regions.empty() && q.painted.empty()) throw Error("give a region: --region NAME or --paint FILE");
  q.target = args.target_object ? Target{painted_target_from_json(*args.target_object, "target.paint")}
                                : parse_target(args.target);
  q.norm = parse_norm(args.norm);
  q.top_k = args.top;
  q.exhaustive = args.exhaustive;
  q.level = args.level;
  return q;
}

}  // namespace geneatlas::query
