#include "geneatlas/image/analysis.h"

#include <chrono>

#include "geneatlas/core/error.h"

namespace geneatlas::image {

namespace {

class Stopwatch {
 public:
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double seconds = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return seconds;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

}  // namespace

ImageAnalysis analyze_image(const cv::Mat& image, const AnalysisOptions& options) {
  GENEATLAS_ASSERT(!image.empty(), "image must not be empty");
  GENEATLAS_ASSERT(options.pixel_size_um > 0, "pixel size must be positive");
  ImageAnalysis a;
  a.width = image.cols;
  a.height = image.rows;
  a.pixel_size_um = options.pixel_size_um;
  Stopwatch clock;
  cv::Mat raw = raw_optical_density(image);
  a.times.optical_density = clock.lap();
  a.flat = flatten_background(std::move(raw), options.pixel_size_um, options.flatten);
  a.times.flatten = clock.lap();
  a.segmentation = segment_tissue(a.flat.od, options.pixel_size_um, options.segmentation);
  a.times.segmentation = clock.lap();
  a.boundary = outer_boundary(a.segmentation, options.pixel_size_um, options.boundary);
  a.times.boundary = clock.lap();
  a.cells =
      detect_cells(a.flat.od, a.segmentation.tissue, options.pixel_size_um, options.cells, image);
  for (const Cell& cell : a.cells.cells) ++a.counts[static_cast<int>(cell.level)];
  a.counts[0] = std::lround(estimate_none_cells(a.segmentation.tissue_area_um2,
                                                static_cast<int>(a.cells.cells.size()),
                                                options.cells.density_per_mm2));
  a.times.cells = clock.lap();
  if (options.find_internal_edges) {
    a.internal = internal_edges(a.flat.od, a.segmentation, options.pixel_size_um, options.internal);
    a.times.internal_edges = clock.lap();
  }
  return a;
}

}  // namespace geneatlas::image
