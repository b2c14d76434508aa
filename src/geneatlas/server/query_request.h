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
//    "norm": "l1" | "chi2", "top": 10, "exhaustive": false}
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/server/section_views.h"

namespace geneatlas::server {

// Expression levels by name, valued as in the paper's eq. 3: high 3 .. none 0.
int expression_level_value(const std::string& name, const std::string& where);

struct QuadSet {
  int level = 0;
  std::vector<int> quads;  // level-`level` quad ids, sorted, unique
};

struct PaintedTarget {
  int level = 0;
  std::vector<int> quads;   // sorted, unique
  std::vector<int> values;  // expression value (0..3) of each quad
  int background = 0;       // value of the region's unpainted quads
};

struct QueryRequest {
  int section = 0;
  std::vector<int> region_ids;       // atlas region ids named in "regions"
  std::optional<QuadSet> region_paint;
  enum class Target { uniform, paint, gene } target = Target::uniform;
  int uniform_value = 0;              // Target::uniform
  PaintedTarget paint;                // Target::paint
  std::string gene;                   // Target::gene
  std::string norm = "l1";
  int top = 10;
  bool exhaustive = false;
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
