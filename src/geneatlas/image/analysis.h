#pragma once
// The whole analysis of one section image: flatten, segment, boundary, cells.
// The same path serves real brightfield ISH images and the phantoms.
#include <opencv2/core.hpp>
#include <vector>

#include "geneatlas/image/boundary.h"
#include "geneatlas/image/cells.h"
#include "geneatlas/image/optical_density.h"
#include "geneatlas/image/pixel_size.h"
#include "geneatlas/image/segmentation.h"

namespace geneatlas::image {

struct AnalysisOptions {
  double pixel_size_um = kDefaultPixelSizeUm;
  FlattenOptions flatten;
  SegmentationOptions segmentation;
  BoundaryOptions boundary;
  CellOptions cells;
  bool find_internal_edges = false;
  InternalEdgeOptions internal;
};

struct StageTimes {  // seconds
  double optical_density = 0, flatten = 0, segmentation = 0, boundary = 0, cells = 0,
         internal_edges = 0;
  double total() const {
    return optical_density + flatten + segmentation + boundary + cells + internal_edges;
  }
};

struct ImageAnalysis {
  int width = 0, height = 0;
  double pixel_size_um = kDefaultPixelSizeUm;
  FlatImage flat;
  Segmentation segmentation;
  BoundaryPoints boundary;
  BoundaryPoints internal;  // empty unless find_internal_edges
  CellDetection cells;
  LevelCounts counts{};  // whole section; none estimated from the tissue area
  StageTimes times;
};

// `image`: CV_8U or CV_16U, grey or BGR (decode.h's result).
ImageAnalysis analyze_image(const cv::Mat& image, const AnalysisOptions& options = {});

}  // namespace geneatlas::image
