#pragma once
// What the fitter needs from an analysed image (docs/fitting.md).
//
// Pixel coordinates: x to the right, y down; pixel (i, j) covers [i, i+1) x [j, j+1), so
// its centre is (i + 0.5, j + 0.5). This is also how viz::rasterize_quads draws.
#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/fit/tint.h"

namespace geneatlas::fit {

struct FitImage {
  // CV_8U, nonzero = brain tissue. Its size is the image size.
  cv::Mat tissue_mask;
  // Points on the outer boundary of the tissue (pixels) and their unit normals pointing
  // out of the tissue (in pixel coordinates, y down). Same number of rows.
  Positions boundary_points;
  Positions boundary_normals;
  // Optional points on internal anatomical edges and unit normals across them (either
  // sign); used only when FitOptions::internal_weight > 0.
  Positions edge_points;
  Positions edge_normals;
  // Optional: the tissue's background tint with the stained cells taken out (tint.h), the
  // evidence of the interior term (FitOptions::interior_weight). Empty: outline only.
  TintImage tint;
  // Micrometres per pixel, for the plausibility check of the affine scale.
  double pixel_size_um = 3.3;
};

}  // namespace geneatlas::fit
