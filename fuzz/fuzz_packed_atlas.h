#pragma once
// The atlas of the packed-file fuzzer and of its seed (fuzz_seeds.cpp): two unit squares
// side by side, one region each, so that files stay small.
#include "geneatlas/atlas/atlas.h"

namespace geneatlas::fuzz {

inline atlas::Atlas packed_test_atlas() {
  atlas::Atlas a;
  a.name = "fuzz";
  a.section = 1;
  a.mesh.vertices.resize(6, 2);
  a.mesh.vertices << 0, 0, 1, 0, 2, 0, 0, 1, 1, 1, 2, 1;
  a.mesh.quads = {{0, 1, 4, 3}, {1, 2, 5, 4}};
  a.mesh.quad_regions = {0, 1};
  a.mesh.crease_edges = {{0, 1}, {1, 2}, {2, 5}, {5, 4}, {4, 3}, {3, 0}, {1, 4}};
  a.regions = {{0, "left", "L", "#ff0000", {}, {}}, {1, "right", "R", "#0000ff", {}, {}}};
  atlas::validate(a);
  return a;
}

}  // namespace geneatlas::fuzz
