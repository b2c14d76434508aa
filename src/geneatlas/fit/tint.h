#pragma once
// The tissue's own background tint, with the stained cells taken out: the evidence for
// anatomy that the interior fit term reads (docs/fitting.md, "Interior term").
//
// Unstained tissue is not uniform: fibre tracts are paler, granule layers darker,
// ventricles empty. A gene's expression is not anatomy, so the tint is the flattened OD
// with every detected cell and dense stained area masked out, averaged over the tissue
// that is left (normalised convolution), on a coarser working grid.
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/image/cells.h"

namespace geneatlas::fit {

struct TintOptions {
  double working_um = 6;     // the tint's pixel size (rounded to a whole number of image pixels)
  double smoothing_um = 8;   // Gaussian sigma of the normalised convolution
  double cell_radius_um = 8; // each detected cell is masked as a disc of this radius
  // Working pixels whose share of usable tissue under the Gaussian is below this are
  // left without a value (NaN): deep inside a dense stained area, or off the tissue.
  double min_support = 0.3;
};

// Tint pixel (u, v) covers image pixels [u s, (u + 1) s) x [v s, (v + 1) s), s = step,
// in the fitter's frame (image_data.h: image pixel (i, j) covers [i, i+1) x [j, j+1)).
struct TintImage {
  cv::Mat od;  // CV_32F, OD above the glass; NaN where there is no usable tissue
  int step = 1;
  bool empty() const { return od.empty(); }
  // Bilinear value at a point in image pixels (fitter frame); NaN outside the grid or
  // next to a pixel without a value.
  float at(double x, double y) const;
};

// `flat_od`: the flattened OD (image::FlatImage::od, CV_32F); `tissue`: CV_8U, nonzero =
// tissue (holes excluded); `cells`: the detected cells (image module convention: pixel
// centres at integers); `dense_areas`: CV_8U, nonzero where stained cells touch (may be
// empty). Throws geneatlas::Error when the images' sizes or types do not match.
TintImage background_tint(const cv::Mat& flat_od, const cv::Mat& tissue, const std::vector<image::Cell>& cells,
                          const cv::Mat& dense_areas, double pixel_size_um, const TintOptions& options = {});

}  // namespace geneatlas::fit
