#pragma once
// Scores of an image analysis against a phantom's truth (docs/phantoms.md).
//
// Frames: the phantom's pixel (i, j) covers [i, i+1) x [j, j+1) (centre at +0.5), the image
// module puts pixel centres at integers; truth positions are shifted by -0.5 here.
#include "geneatlas/image/analysis.h"
#include "geneatlas/phantom/phantom.h"
#include "truth.h"

namespace geneatlas::image::test {

struct PhantomScore {
  double tissue_dice = 0;   // Segmentation::tissue against the true tissue mask
  double outline_dice = 0;  // Segmentation::mask against the true mask with holes filled
  BoundaryScore boundary;   // against the edges of the true mask's outer contours
  CellScore cells;          // expressing true cells, matched within `match_radius_px`
  bool flagged = false;     // the analysis reported a quality issue
};

// `match_radius_px`: one cell radius.
PhantomScore score_phantom(const ImageAnalysis& analysis, const phantom::Phantom& phantom,
                           double match_radius_px);

}  // namespace geneatlas::image::test
