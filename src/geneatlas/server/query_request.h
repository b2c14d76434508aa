#pragma once
// The body of POST /api/query (docs/http_api.md), validated against the atlas before any
// expression data is read: the same options as the CLI `geneatlas query`.
//
//   {"section": 6,
//    "regions": ["Thalamus"],                      // names, acronyms or covered structures
//    "region_paint": {"level": 3, "quads": [..]},   // optional: painted quads, intersected
//                                                  // with the regions when both are given
//    "target": "high" | "medium" | "low" | "none" | {"gene": "Neurod6"}
//              | {"paint": {"level": 3, "quads": [[q, "high"], ...], "background": "none"}},
//    "norm": "l1" | "chi2", "top": 10, "exhaustive": false, "level": 5}
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/query/query.h"
#include "geneatlas/server/section_views.h"

namespace geneatlas::server {

struct QueryRequest {
  int section = 0;
  std::vector<int> region_ids;       // atlas region ids named in "regions"
  std::optional<query::QuadSet> region_paint;  // quads sorted, unique (query/query_json.h)
  enum class Target { uniform, paint, gene } target = Target::uniform;
  query::Level uniform_level = query::Level::none;  // Target::uniform
  query::PaintedTarget paint;                        // Target::paint: one stroke per level
  std::string gene;                   // Target::gene
  std::string norm = "l1";
  int top = 10;
  bool exhaustive = false;
  int level = query::kFinestLevel;  // the comparison level, 0..5
};

struct QueryLimits {
  int max_top = 1000;
};

// Throws HttpError: 400 for a malformed or missing field, an unknown key, an empty
// selection, a quad id out of range, a repeated quad, top outside [1, max_top]; 404 for an
// unknown section or region.
QueryRequest parse_query_request(const nlohmann::json& body, const SectionViews& sections,
                                 const QueryLimits& limits = {});

}  // namespace geneatlas::server
