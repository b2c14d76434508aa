#pragma once
// Query regions as sets of level-5 quads, kept as ascending, disjoint, non-adjacent runs.
#include <span>
#include <string>
#include <vector>

#include "geneatlas/query/query.h"

namespace geneatlas::query {

using Runs = std::vector<QuadRange>;

// Sorts and merges overlapping or adjacent runs.
Runs merge_runs(Runs runs);
Runs intersect_runs(const Runs& a, const Runs& b);
std::int64_t run_quads(const Runs& runs);

// The level-5 quads under a quad set. Throws geneatlas::Error (naming `what`) for a level
// outside 0..5 or a quad outside the level. An empty set gives no runs.
Runs finest_runs(const QuadSet& set, int num_level0_quads, const std::string& what);

// The atlas regions a query name means: the region whose name or acronym it is, else every
// region that covers an ontology structure of that name or acronym (case-insensitive).
// Throws geneatlas::Error when there is none.
std::vector<int> regions_named(const atlas::Atlas& atlas, const std::string& name);

// The query's region (see Query). Throws geneatlas::Error for unknown names, invalid or
// empty painted sets, no region at all, and an empty result.
Runs resolve_region(const atlas::Atlas& atlas, std::span<const std::string> names,
                    std::span<const QuadSet> painted);

// The level-0 quads ordered by region (ascending region id), then by quad: a storage order in
// which every atlas region is one run of consecutive quads.
std::vector<std::int32_t> region_grouped_order(const atlas::Atlas& atlas);

}  // namespace geneatlas::query
