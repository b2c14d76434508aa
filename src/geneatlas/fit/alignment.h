#pragma once
// Affine alignment of an atlas onto a tissue mask by principal component analysis
// (paper sec. 3.1), and the overlap error used to choose between candidate alignments
// and to judge a fit.
#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::fit {

// Area, centroid and covariance (second central moments divided by the area) of a region.
struct Moments {
  double area = 0;
  Vec2 centroid = Vec2::Zero();
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
};

// Moments of the nonzero pixels of a CV_8U mask, in pixel coordinates (pixel centres at
// i + 0.5, j + 0.5). Throws geneatlas::Error if the mask is empty or not CV_8U.
Moments mask_moments(const cv::Mat& mask);

// Exact moments of the union of the quads of `level` at `positions` (any frame, any
// orientation: areas are taken unsigned per quad).
Moments quad_moments(const subdiv::Level& level, const Positions& positions);

// The four maps atlas -> pixel that take the atlas's centroid to the tissue's and its
// principal axes onto the tissue's, scaled per axis by sqrt(tissue eigenvalue / atlas
// eigenvalue): one per choice of the two axis signs, so two are mirror images of the
// other two. Throws geneatlas::Error if either covariance is degenerate.
std::array<viz::PixelMap, 4> pca_candidates(const Moments& atlas, const Moments& tissue);

// The candidates an alignment starts from: the four pca_candidates, and, when either
// outline is nearly round (the square root of its covariance's eigenvalue ratio below
// `round_axis_ratio`), also the maps that turn the atlas by every multiple of 30 degrees,
// mirrored or not, scaled by sqrt(tissue area / atlas area), centroid onto centroid. A
// nearly round outline's principal axes say little about its orientation (the front of
// a coronal series, where the olfactory bulbs and the frontal cortex make a disc), and
// a candidate turned by up to 15 degrees still refines onto the right pose.
std::vector<viz::PixelMap> alignment_candidates(const Moments& atlas, const Moments& tissue, double round_axis_ratio);

// Square root of the ratio of the covariance's eigenvalues (major / minor), >= 1.
double axis_ratio(const Moments& moments);

// Closed loops of level-k vertex ids that bound the mesh: the outer crease curves
// (right_region < 0) chained end to start. In the atlas frame (y up) the brain lies to
// the left of each loop, so outer loops run counter-clockwise and holes clockwise.
std::vector<std::vector<int>> outline_loops(const subdiv::Hierarchy& hierarchy,
                                            const std::vector<subdiv::CreaseCurve>& curves, int k);

// CV_8U mask (255 inside) of the region bounded by the loops, drawn at `positions`
// (pixels) with the same half-pixel convention as viz::rasterize_quads.
cv::Mat rasterize_outline(const std::vector<std::vector<int>>& loops, const Positions& positions,
                          cv::Size size);

// Area of the pixels inside exactly one of the two masks divided by the area of
// `tissue_mask` (paper sec. 3.1): 0 for a perfect overlap, 1 for an empty outline.
// Throws geneatlas::Error if the sizes differ or the tissue is empty.
double overlap_error(const cv::Mat& outline_mask, const cv::Mat& tissue_mask);

// A robust distance between the image's boundary points and an outline (loops of vertex
// ids into `positions`, same units): the mean of the smallest `keep` fraction of the
// distances from each point to the outline's polygon, plus the same mean of the distances
// from each outline vertex to the nearest point. Unlike the overlap error it is not
// dominated by a piece of tissue that is missing, or by debris stuck to the tissue, so it
// tells a correct alignment of the rest from a wrong (turned or mirrored) one.
// Throws geneatlas::Error if there are no points or no outline vertices.
double trimmed_outline_distance(const Positions& points, const std::vector<std::vector<int>>& loops,
                                const Positions& positions, double keep);

}  // namespace geneatlas::fit
