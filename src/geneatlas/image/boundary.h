#pragma once
// Boundary points b_j with unit outward normals n_j (the paper's figure 9), for fitting.
//
// Coordinates are pixels, x right, y down, origin at the top-left corner of the
// top-left pixel's centre (pixel (i, j) is the point x = i, y = j). "Outward" points from
// the tissue into the background. to_um scales to µm (still y down, same origin).
#include <opencv2/core.hpp>
#include <vector>

#include "geneatlas/core/geometry.h"
#include "geneatlas/image/segmentation.h"

namespace geneatlas::image {

struct BoundaryOptions {
  double spacing_um = 10;            // arc length between consecutive points
  double position_smoothing_um = 5;  // Gaussian sigma along the contour for positions
  double normal_smoothing_um = 20;   // ... for the tangent, so pixel steps do not tilt normals
  bool refine_subpixel = true;       // move each point along its normal onto the threshold crossing
};

struct BoundaryPoints {
  Positions points;        // n x 2, pixels
  Positions normals;       // n x 2, unit length
  std::vector<int> piece;  // index into Segmentation::outlines of each point's outline
  int size() const { return static_cast<int>(points.rows()); }
};

// Points along the outer contour of every kept piece (holes are not boundary: the atlas
// fits the section's outline), in contour order.
BoundaryPoints outer_boundary(const Segmentation& segmentation, double pixel_size_um,
                              const BoundaryOptions& options = {});

struct InternalEdgeOptions {
  double cell_removal_um = 25;   // grey opening this wide removes stained cells first
  double smoothing_um = 10;      // Gaussian sigma before the gradient; sets the working resolution
  double min_length_um = 300;    // shorter edge curves are dropped
  double min_step_od = 0.03;     // edge strength: OD step across the edge
  double border_margin_um = 60;  // edges this close to non-tissue (outline, holes) are ignored
  double spacing_um = 10;
};

// Long, strong intensity edges inside the tissue (e.g. cerebellar or hippocampal
// borders) as points with unit normals pointing toward the lighter side, unordered.
// Outlines of holes are not included (they are tissue/background edges, see
// Segmentation::tissue). `flat_od` is the flattened OD image segmented.
BoundaryPoints internal_edges(const cv::Mat& flat_od, const Segmentation& segmentation,
                              double pixel_size_um, const InternalEdgeOptions& options = {});

// The same points in µm (x right, y down); normals are unchanged by the uniform scale.
Positions to_um(const Positions& pixels, double pixel_size_um);

}  // namespace geneatlas::image
