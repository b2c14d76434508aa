#include "geneatlas/atlas/subdivided.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::atlas {

std::uint64_t subdivided_atlas_bytes(const Atlas& atlas, int k) {
  // Per level-k quad: its four vertex ids and region in the atlas (20 bytes), and in the
  // JSON document an array of four numbers and a region number (about 160 bytes) and
  // their text (about 30); about one vertex per quad, a pair of numbers (16 + 120 + 25).
  constexpr double kBytesPerQuad = 20 + 160 + 30 + 16 + 120 + 25;
  const double quads = std::ldexp(static_cast<double>(atlas.mesh.num_quads()), 2 * k);
  return subdiv::Hierarchy::estimated_bytes(atlas.mesh, k) + static_cast<std::uint64_t>(std::min(quads * kBytesPerQuad, 1e19));
}

Atlas subdivided_atlas(const Atlas& atlas, int k, std::uint64_t max_bytes) {
  if (k < 0 || k > 8) throw Error(fmt::format("subdivision level {} is outside [0, 8]", k));
  if (const std::uint64_t bytes = subdivided_atlas_bytes(atlas, k); bytes > max_bytes)
    throw Error(fmt::format("level {} of atlas \"{}\" ({} quads) has {} quads and needs about {:.1f} GB, more than "
                            "the limit of {:.1f} GB; refused before subdividing",
                            k, atlas.name, atlas.mesh.num_quads(),
                            static_cast<std::uint64_t>(atlas.mesh.num_quads()) << (2 * k), bytes / 1e9, max_bytes / 1e9));
  const subdiv::Hierarchy hierarchy(atlas.mesh, k, max_bytes);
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
