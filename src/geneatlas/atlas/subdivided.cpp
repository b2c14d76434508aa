#include "geneatlas/atlas/subdivided.h"

#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::atlas {

Atlas subdivided_atlas(const Atlas& atlas, int k) {
  const subdiv::Hierarchy hierarchy(atlas.mesh, k);
  const subdiv::Level& level = hierarchy.level(k);
  Atlas out = atlas;
  out.level = atlas.level + k;
  out.mesh.vertices = hierarchy.positions(atlas.mesh.vertices, k);
  out.mesh.quads = level.quads;
  out.mesh.quad_regions = level.quad_regions;
  out.mesh.crease_edges.clear();
  for (int e = 0; e < level.num_edges(); ++e)
    if (level.edge_is_crease[e]) out.mesh.crease_edges.push_back(level.edges[e]);
  return out;
}

}  // namespace geneatlas::atlas
