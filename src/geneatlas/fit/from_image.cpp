#include "geneatlas/fit/from_image.h"

namespace geneatlas::fit {

FitImage fit_image(const image::ImageAnalysis& analysis, const FitOptions& options) {
  FitImage out;
  out.tissue_mask = analysis.segmentation.mask;
  const Eigen::RowVector2d half_pixel(0.5, 0.5);
  out.boundary_points = analysis.boundary.points.rowwise() + half_pixel;
  out.boundary_normals = analysis.boundary.normals;
  if (analysis.internal.size() > 0) {
    out.edge_points = analysis.internal.points.rowwise() + half_pixel;
    out.edge_normals = analysis.internal.normals;
  }
  out.pixel_size_um = analysis.pixel_size_um;
  if (options.interior_weight > 0 && !analysis.flat.od.empty() && !analysis.segmentation.tissue.empty())
    out.tint = background_tint(analysis.flat.od, analysis.segmentation.tissue, analysis.cells.cells,
                               analysis.cells.dense_areas, analysis.pixel_size_um);
  return out;
}

}  // namespace geneatlas::fit
