#pragma once
// A query as `geneatlas query` spells it (docs/query.md): regions by name, a paint file, a
// target as text, the norm's name. Shared by the CLI and the Python module, so both read
// the same parameters with the same messages.
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/query/query.h"

namespace geneatlas::query {

struct QueryArguments {
  int section = 0;
  std::vector<std::string> regions;  // names, acronyms or covered structures
  std::string paint;                 // painted region file {"level", "quads"}; empty for none
  std::optional<nlohmann::json> paint_object;   // ... or that file's JSON object
  std::string target = "high";       // high|medium|low|none, gene:NAME or paint:FILE
  std::optional<nlohmann::json> target_object;  // a painted target's JSON object instead
  std::string norm = "l1";           // l1 or chi2
  int top = 10;
  bool exhaustive = false;
  int level = kFinestLevel;
};

// A painted region file, read by the HTTP API's parser (query_json.h); errors name the file
// (when it cannot be read or is not JSON) and then the field.
QuadSet read_region_paint_file(const std::string& path);
// "high" etc., "gene:NAME" or "paint:FILE" (a painted target file).
Target parse_target(const std::string& text);
// "l1" or "chi2".
Norm parse_norm(const std::string& text);

// The query; throws geneatlas::Error for a bad target, norm, paint file or object, or when
// no region is given (names or paint). run_query checks the rest.
Query make_query(const QueryArguments& args);

}  // namespace geneatlas::query
