#include "geneatlas/fit/output.h"

#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::fit {

nlohmann::json to_json(const FitResult& result) {
  nlohmann::json vertices = nlohmann::json::array();
  for (Eigen::Index v = 0; v < result.vertices.rows(); ++v)
    vertices.push_back({result.vertices(v, 0), result.vertices(v, 1)});
  const auto& a = result.affine.linear;
  return {
      {"section", result.section},
      {"atlas", result.atlas_name},
      {"plane", result.plane == atlas::Plane::unknown ? nlohmann::json() : nlohmann::json(atlas::plane_name(result.plane))},
      {"plane_index", result.plane_index ? nlohmann::json(*result.plane_index) : nlohmann::json()},
      {"level", result.level},
      {"image", {{"width", result.image_size.width}, {"height", result.image_size.height}}},
      {"affine",
       {{"linear", {{a(0, 0), a(0, 1)}, {a(1, 0), a(1, 1)}}},
        {"offset", {result.affine.offset.x(), result.affine.offset.y()}}}},
      {"vertices", vertices},
      {"error_affine", result.error_affine},
      {"error", result.error},
      {"flagged", result.flagged},
      {"reasons", result.reasons},
      {"iterations", result.iterations},
      {"matched_points", result.matched_points},
      {"deformation_weight", result.deformation_weight},
      {"interior",
       {{"term", result.interior.used ? "anatomy" : "outline only"},
        {"curves", result.interior.curves},
        {"visible_curves", result.interior.visible_curves},
        {"matched", result.interior.matched},
        {"median_contrast", result.interior.median_contrast},
        {"note", result.interior.note}}},
      {"timings_ms",
       {{"affine", result.timings.affine_ms}, {"local", result.timings.local_ms}, {"total", result.timings.total_ms}}},
  };
}

cv::Mat label_image(const Fitter& fitter, const FitResult& result) {
  std::vector<int> region_ids;
  for (const atlas::Region& region : fitter.atlas().regions) region_ids.push_back(region.id);
  return viz::rasterize_regions(fitter.hierarchy().level(result.level), fitter.level_positions(result),
                                region_ids, result.image_size);
}

cv::Mat draw_overlay(const Fitter& fitter, const FitResult& result, const cv::Mat& image) {
  if (image.size() != result.image_size || image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3))
    throw Error("overlay: the image must be 8-bit gray or BGR and of the fitted image's size");
  cv::Mat picture;
  if (image.channels() == 1) cv::cvtColor(image, picture, cv::COLOR_GRAY2BGR);
  else picture = image.clone();
  const Positions level = fitter.level_positions(result);
  const auto polylines = subdiv::crease_polylines(fitter.hierarchy(), fitter.curves(), level, result.level);
  const int thickness = std::max(1, image.cols / 600);
  constexpr int kShift = 4;
  for (const subdiv::CurvePolyline& line : polylines) {
    std::vector<cv::Point> points;
    for (Eigen::Index i = 0; i < line.points.rows(); ++i)
      points.emplace_back(cvRound(line.points(i, 0) * (1 << kShift)), cvRound(line.points(i, 1) * (1 << kShift)));
    const cv::Scalar color = line.right_region < 0 ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 220, 255);
    cv::polylines(picture, points, line.closed, color, thickness, cv::LINE_AA, kShift);
  }
  return picture;
}

}  // namespace geneatlas::fit
