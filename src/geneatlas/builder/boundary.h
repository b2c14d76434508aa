#pragma once
// The network of region boundaries of a label image, traced along pixel edges.
//
// Geometry: atlas µm, x toward the image's right (posterior), y up (dorsal): the pixel
// corner at column i, row j (y down) is the atlas point (i * pixel_um, (rows - j) * pixel_um).
// Nodes are junctions where three or more labels meet (the outside, 0, counts as a label)
// and sharp corners; chains run between nodes, or are closed loops through no node.
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"

namespace geneatlas::builder {

struct BoundaryChain {
  std::vector<Vec2> points;  // first and last are the end nodes' positions (open chains)
  bool closed = false;       // closed: points[0] is not repeated at the end
  int first_node = -1, last_node = -1;
  int left_label = 0, right_label = 0;  // labels on either side, left of the direction of travel
  double length() const;
};

struct BoundaryNetwork {
  std::vector<Vec2> nodes;
  std::vector<BoundaryChain> chains;
  double pixel_um = 1;
  int rows = 0, cols = 0;
};

// Traces every pixel edge between different labels of a CV_32S image (pinch points must
// be opened first: clean_labels). Throws geneatlas::Error when the image has no boundary.
BoundaryNetwork trace_boundaries(const cv::Mat& labels, double pixel_um);

// Joins the end nodes of chains shorter than `min_chain_um` into one node (their
// midpoint), and splits chains at sharp corners: points where the boundary, smoothed
// over `corner_window_um`, turns by more than `corner_angle_deg`.
void simplify_network(BoundaryNetwork& network, double min_chain_um, double corner_window_um,
                      double corner_angle_deg);

// The chain's points smoothed by a Gaussian of `sigma_um` along its length (end nodes
// fixed; closed chains wrap around).
std::vector<Vec2> smoothed_points(const BoundaryChain& chain, double sigma_um);

// Distance from p to the polyline (closed: including the last-to-first segment).
double distance_to_polyline(const Vec2& p, const std::vector<Vec2>& polyline, bool closed);

}  // namespace geneatlas::builder
