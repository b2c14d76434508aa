#pragma once
// A brain-like test atlas: an ellipse of `length_um` x `height_um` (x posterior, y dorsal)
// meshed by a 2n x n grid mapped onto the ellipse, with regions named like the default
// atlas's (Isocortex along the dorsal edge, OLF anterior, CB posterior, a VS hole, fibre
// tracts under the cortex, STR, TH, MY). Creases between regions and on the boundary are
// derived from the regions; crease vertices where crease counts are not two.
#include "geneatlas/atlas/atlas.h"

namespace geneatlas::test {

atlas::Atlas ellipse_atlas(double length_um = 2400, double height_um = 1400, int n = 6);

}  // namespace geneatlas::test
