#pragma once
// The coarse quad mesh M0 of a boundary network: each chain becomes a control polygon
// (adaptive resampling of the smoothed chain), the polygons are the constraints of a
// constrained Delaunay triangulation refined to a minimum angle, triangles are paired
// into quads where the pair is convex and well shaped, and every triangle and quad is
// split once (triangle -> 3 quads, quad -> 4), which makes an all-quad conforming mesh.
// Chain edges are crease edges; network nodes are crease vertices.
#include <opencv2/core.hpp>

#include "geneatlas/builder/boundary.h"
#include "geneatlas/mesh/quad_mesh.h"

namespace geneatlas::builder {

struct MeshOptions {
  double tolerance_um = 20;    // control polygon: max distance of the chain from a segment
  double max_segment_um = 600; // and max segment length
  double smoothing_um = 25;    // sigma of the chain smoothing before resampling
  bool pair_triangles = true;  // quad-dominant before the split (fewer quads)
  double max_pair_deviation_deg = 60;  // a paired quad's corners stay within 90 +- this
  double min_angle_deg = 0;    // Delaunay refinement to this minimum angle (0: none)
};

struct MeshResult {
  mesh::QuadMesh mesh;  // quad_regions are label values of `labels`
  int triangles = 0;
};

// Throws geneatlas::Error when the network cannot be meshed (e.g. no region inside).
MeshResult build_quad_mesh(const BoundaryNetwork& network, const cv::Mat& labels, const MeshOptions& options);

}  // namespace geneatlas::builder
