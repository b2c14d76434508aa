#pragma once
// The level-k mesh of an atlas as an atlas of its own (same region table), for export.
#include <cstdint>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::atlas {

// Level-k vertices, quads (quad-tree order), crease edges and region ids; the crease
// vertices are the original ones (level-0 vertex ids are kept at every level). Throws
// geneatlas::Error before any work when subdivided_atlas_bytes exceeds `max_bytes`.
Atlas subdivided_atlas(const Atlas& atlas, int k, std::uint64_t max_bytes = subdiv::kMaxHierarchyBytes);

// Memory of subdividing `atlas` k times and writing the result as JSON (the hierarchy, the
// level-k atlas and its JSON document and text), estimated from its level-0 counts.
std::uint64_t subdivided_atlas_bytes(const Atlas& atlas, int k);

}  // namespace geneatlas::atlas
