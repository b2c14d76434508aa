#pragma once
// A small two-section atlas set for the server tests: section 6 is a T-junction of three
// regions named like the paper's (Isocortex on top, Thalamus lower right, Hypothalamus
// lower left), section 11 a grid split by one crease. Micrometres, 500 um per grid cell.
#include <vector>

#include "geneatlas/atlas/atlas.h"

namespace geneatlas::test {

inline constexpr double kTestCellUm = 500.0;

std::vector<atlas::Atlas> server_test_atlases();

}  // namespace geneatlas::test
