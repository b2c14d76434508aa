#pragma once
// The level-k mesh of an atlas as an atlas of its own (same region table), for export.
#include "geneatlas/atlas/atlas.h"

namespace geneatlas::atlas {

// Level-k vertices, quads (quad-tree order), crease edges and region ids; the crease
// vertices are the original ones (level-0 vertex ids are kept at every level).
Atlas subdivided_atlas(const Atlas& atlas, int k);

}  // namespace geneatlas::atlas
