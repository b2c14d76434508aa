#pragma once
// Scores of an analysis against a synthetic section's truth.
#include <vector>

#include "geneatlas/image/boundary.h"
#include "geneatlas/image/cells.h"
#include "synthetic_section.h"

namespace geneatlas::image::test {

struct BoundaryScore {
  double mean_distance_px = 0;
  double max_distance_px = 0;
  double median_normal_error_deg = 0;
  double max_normal_error_deg = 0;
};

// The score of boundary points from each point's distance to the true outline and the angle
// between its normal and the true outward normal (both in point order, the same length).
BoundaryScore summarize_boundary(const std::vector<double>& distances_px,
                                 std::vector<double> normal_errors_deg);

// Distances of the points to the nearest true outline (pieces only: holes are not outer
// boundary) and the angles between the normals and that outline's outward normal.
BoundaryScore score_boundary(const BoundaryPoints& points, const std::vector<Ellipse>& outlines);

struct CellScore {
  int truth = 0, detected = 0, matched = 0, level_correct = 0;
  double precision() const { return detected ? static_cast<double>(matched) / detected : 0; }
  double recall() const { return truth ? static_cast<double>(matched) / truth : 0; }
  double f1() const { return matched ? 2 * precision() * recall() / (precision() + recall()) : 0; }
  double level_accuracy() const {
    return matched ? static_cast<double>(level_correct) / matched : 0;
  }
};

// One-to-one matching, closest pairs first, within max_distance_px.
CellScore score_cells(const std::vector<Cell>& detected, const std::vector<TrueCell>& truth,
                      double max_distance_px);

}  // namespace geneatlas::image::test
