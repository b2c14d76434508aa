#include "geneatlas/image/report.h"

#include <fmt/format.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::image {

namespace {

cv::Point2d to_point(const BoundaryPoints& b, Eigen::Index i) {
  return {b.points(i, 0), b.points(i, 1)};
}

void draw_points_with_normals(cv::Mat& picture, const BoundaryPoints& b,
                              const cv::Scalar& point_color, const cv::Scalar& normal_color,
                              double normal_length) {
  for (Eigen::Index i = 0; i < b.points.rows(); ++i) {
    const cv::Point2d p = to_point(b, i);
    const cv::Point2d tip = p + normal_length * cv::Point2d(b.normals(i, 0), b.normals(i, 1));
    cv::line(picture, p, tip, normal_color, 1, cv::LINE_AA);
    cv::circle(picture, p, 1, point_color, cv::FILLED, cv::LINE_AA);
  }
}

void write_png(const std::filesystem::path& file, const cv::Mat& picture) {
  bool written = false;
  try {
    written = cv::imwrite(file.string(), picture);
  } catch (const cv::Exception& e) {
    throw Error(fmt::format("{}: cannot write the picture: {}", file.string(), e.what()));
  }
  if (!written) throw Error(fmt::format("{}: cannot write the picture", file.string()));
}

}  // namespace

cv::Mat display_bgr8(const cv::Mat& image) {
  cv::Mat eight;
  if (image.depth() == CV_16U)
    image.convertTo(eight, CV_8U, 1.0 / 257);
  else
    eight = image;
  cv::Mat bgr;
  if (eight.channels() == 1)
    cv::cvtColor(eight, bgr, cv::COLOR_GRAY2BGR);
  else
    bgr = eight.clone();
  return bgr;
}

cv::Scalar level_color(CellLevel level) {
  switch (level) {
    case CellLevel::high:
      return {0, 0, 255};
    case CellLevel::medium:
      return {0, 140, 255};
    case CellLevel::low:
      return {0, 230, 255};
    case CellLevel::none:
      return {128, 128, 128};
  }
  return {};
}

cv::Mat boundary_overlay(const cv::Mat& image, const ImageAnalysis& analysis) {
  cv::Mat picture = display_bgr8(image);
  cv::drawContours(picture, analysis.segmentation.outlines, -1, cv::Scalar(0, 255, 255), 1);
  const double normal_length = 30.0 / analysis.pixel_size_um;  // 30 µm ticks
  draw_points_with_normals(picture, analysis.internal, {255, 80, 0}, {255, 200, 0}, normal_length);
  draw_points_with_normals(picture, analysis.boundary, {0, 0, 255}, {0, 180, 0}, normal_length);
  return picture;
}

cv::Mat cells_overlay(const cv::Mat& image, const ImageAnalysis& analysis) {
  cv::Mat picture = display_bgr8(image);
  if (!analysis.cells.dense_areas.empty()) {
    std::vector<std::vector<cv::Point>> dense;
    cv::findContours(analysis.cells.dense_areas.clone(), dense, cv::RETR_LIST,
                     cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(picture, dense, -1, cv::Scalar(255, 255, 0), 1, cv::LINE_AA);
  }
  // 9 µm circles; an estimated cell (inside a dense area) is a dot of its level's colour.
  const double radius = 9.0 / analysis.pixel_size_um;
  for (const Cell& cell : analysis.cells.cells)
    cv::circle(picture, cv::Point2d(cell.position.x(), cell.position.y()),
               cell.estimated ? 1 : static_cast<int>(std::lround(radius)), level_color(cell.level),
               cell.estimated ? cv::FILLED : 1, cv::LINE_AA);
  return picture;
}

void write_cells_csv(const std::filesystem::path& file, const std::vector<Cell>& cells) {
  std::ofstream out(file);
  if (!out) throw Error(fmt::format("{}: cannot open for writing", file.string()));
  out << "x,y,level,estimated\n";
  for (const Cell& cell : cells)
    out << fmt::format("{:.2f},{:.2f},{},{}\n", cell.position.x(), cell.position.y(),
                       to_string(cell.level), cell.estimated ? 1 : 0);
  if (!out) throw Error(fmt::format("{}: write failed", file.string()));
}

nlohmann::json summary_json(const ImageAnalysis& a, const AnalysisOptions& options) {
  const Segmentation& s = a.segmentation;
  nlohmann::json issues = nlohmann::json::array();
  for (const QualityIssue& issue : s.quality.issues)
    issues.push_back({{"flag", to_string(issue.flag)}, {"reason", issue.reason}});
  return {
      {"image", {{"width", a.width}, {"height", a.height}, {"pixel_size_um", a.pixel_size_um}}},
      {"quality", {{"ok", s.quality.ok()}, {"issues", issues}}},
      {"segmentation",
       {{"area_um2", s.area_um2},
        {"tissue_area_um2", s.tissue_area_um2},
        {"pieces_kept", s.outlines.size()},
        {"threshold_od", s.threshold_od},
        {"background_od", s.background_od},
        {"background_noise_od", s.background_noise_od},
        {"tissue_od", s.tissue_od},
        {"glass_visible", s.glass_visible},
        {"contamination_um2", s.contamination_um2},
        {"solidity", s.solidity},
        {"illumination_range_od", a.flat.illumination_range_od}}},
      {"boundary",
       {{"points", a.boundary.size()},
        {"spacing_um", options.boundary.spacing_um},
        {"internal_points", a.internal.size()}}},
      {"cells",
       {{"high", a.counts[3]},
        {"medium", a.counts[2]},
        {"low", a.counts[1]},
        {"none_estimated", a.counts[0]},
        {"reference_od", a.cells.reference_od},
        {"estimated_in_dense_areas", a.cells.estimated_cells},
        {"cell_integrated_od", a.cells.cell_integrated_od},
        {"stain_od_bgr",
         {a.cells.stain[0], a.cells.stain[1], a.cells.stain[2]}},
        {"stain_angle_limit_deg", a.cells.stain_angle_limit_deg},
        {"rejected_by_colour", a.cells.rejected_by_colour},
        {"thresholds_od",
         {{"low", options.cells.low_od},
          {"medium", options.cells.medium_od},
          {"high", options.cells.high_od}}},
        {"density_per_mm2", options.cells.density_per_mm2}}},
      {"seconds",
       {{"optical_density", a.times.optical_density},
        {"flatten", a.times.flatten},
        {"segmentation", a.times.segmentation},
        {"boundary", a.times.boundary},
        {"cells", a.times.cells},
        {"internal_edges", a.times.internal_edges}}},
  };
}

void write_analysis(const std::filesystem::path& directory, const cv::Mat& image,
                    const ImageAnalysis& analysis, const AnalysisOptions& options) {
  std::error_code ec;
  std::filesystem::create_directories(directory, ec);
  if (ec)
    throw Error(
        fmt::format("{}: cannot create the output folder: {}", directory.string(), ec.message()));
  write_png(directory / "mask.png", analysis.segmentation.mask);
  write_png(directory / "boundary.png", boundary_overlay(image, analysis));
  write_png(directory / "cells.png", cells_overlay(image, analysis));
  write_cells_csv(directory / "cells.csv", analysis.cells.cells);
  std::ofstream json(directory / "summary.json");
  if (!json)
    throw Error(fmt::format("{}: cannot open for writing", (directory / "summary.json").string()));
  json << summary_json(analysis, options).dump(2) << '\n';
}

}  // namespace geneatlas::image
