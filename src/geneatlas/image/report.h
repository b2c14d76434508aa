#pragma once
// What `geneatlas analyze` writes: overlays, the cell list and a JSON summary.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <vector>

#include "geneatlas/image/analysis.h"

namespace geneatlas::image {

// 8-bit BGR copy of a decoded image (16 bit scaled down, grey expanded), for drawing on.
cv::Mat display_bgr8(const cv::Mat& image);

// Boundary points (red) with their outward normals (green ticks), internal edge points
// (blue) with theirs, the outline of the mask (yellow).
cv::Mat boundary_overlay(const cv::Mat& image, const ImageAnalysis& analysis);

// Each cell circled in its level's colour: high red, medium orange, low yellow (BGR in
// level_color); the dense areas outlined in cyan, with their estimated cells as dots.
cv::Mat cells_overlay(const cv::Mat& image, const ImageAnalysis& analysis);
cv::Scalar level_color(CellLevel level);

// CSV with header `x,y,level`: pixel coordinates (y down), level high|medium|low.
void write_cells_csv(const std::filesystem::path& file, const std::vector<Cell>& cells);

// Sizes, levels, thresholds, areas, quality flags with reasons, counts, stage times.
nlohmann::json summary_json(const ImageAnalysis& analysis, const AnalysisOptions& options);

// Writes mask.png, boundary.png, cells.png, cells.csv and summary.json into `directory`
// (created if missing). Throws geneatlas::Error when a file cannot be written.
void write_analysis(const std::filesystem::path& directory, const cv::Mat& image,
                    const ImageAnalysis& analysis, const AnalysisOptions& options);

}  // namespace geneatlas::image
