#pragma once
// Pictures of an atlas at a subdivision level (the paper's figure 6): quads, regions
// filled with their colours, crease curves thick, crease vertices as dots.
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "geneatlas/atlas/atlas.h"

namespace geneatlas::viz {

struct RenderOptions {
  int level = 0;
  int width_px = 1600;      // picture width; height follows the atlas's aspect ratio
  bool fill_regions = true;
  bool draw_quads = true;
  bool draw_creases = true;
  bool draw_crease_vertices = true;
};

// Maps atlas coordinates (um, y up) to picture pixels (y down) with a margin.
struct PictureFrame {
  double scale = 1, min_x = 0, max_y = 0, margin = 20;
  int width = 0, height = 0;
  cv::Point2d to_pixel(double x, double y) const {
    return {margin + (x - min_x) * scale, margin + (max_y - y) * scale};
  }
};
PictureFrame frame_for(const Positions& points, int width_px);

// BGR picture.
cv::Mat render_png(const atlas::Atlas& atlas, const RenderOptions& options);
// Standalone SVG document.
std::string render_svg(const atlas::Atlas& atlas, const RenderOptions& options);

// Writes .png or .svg by the file's extension; throws geneatlas::Error otherwise.
void render_to_file(const atlas::Atlas& atlas, const RenderOptions& options,
                    const std::filesystem::path& file);

// "#rrggbb" -> BGR.
cv::Scalar parse_color(const std::string& hex);

}  // namespace geneatlas::viz
