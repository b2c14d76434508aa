#pragma once
// OpenSubdiv Far as the reference Catmull-Clark implementation for tests and benchmarks:
// a TopologyRefiner built from an atlas mesh with the settings under which the paper's
// scheme and Catmull-Clark agree (tests/subdiv/opensubdiv_test.cpp says why).
#include <memory>
#include <vector>

#include <opensubdiv/far/topologyRefiner.h>

#include "geneatlas/core/geometry.h"
#include "geneatlas/mesh/quad_mesh.h"

namespace geneatlas::test {

// Catmark, boundary interpolation of edges only, crease edges infinitely sharp, crease
// vertices infinitely sharp corners. Not yet refined.
std::unique_ptr<OpenSubdiv::Far::TopologyRefiner> make_osd_refiner(const mesh::QuadMesh& mesh);

// Uniformly refined to `level` (with full topology at the last level when asked, so that
// its edges can be looked up).
std::unique_ptr<OpenSubdiv::Far::TopologyRefiner> refined_osd_refiner(const mesh::QuadMesh& mesh,
                                                                      int level,
                                                                      bool full_topology);

// Positions of every level 0 .. refiner.GetMaxLevel() in OpenSubdiv's numbering, by
// PrimvarRefiner in double precision.
std::vector<Positions> osd_level_positions(const OpenSubdiv::Far::TopologyRefiner& refiner,
                                           const Positions& level0);

}  // namespace geneatlas::test
