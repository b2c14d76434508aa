#include "geneatlas/viz/render.h"

#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::viz {
namespace {

struct Scene {
  subdiv::Hierarchy hierarchy;
  Positions points;
  std::vector<subdiv::CurvePolyline> curves;
  PictureFrame frame;
};

Scene make_scene(const atlas::Atlas& atlas, const RenderOptions& options) {
  if (options.level < 0 || options.level > 7)
    throw Error(fmt::format("render level {} is outside [0, 7]", options.level));
  if (options.width_px < 16 || options.width_px > 20000)
    throw Error(fmt::format("picture width {} px is outside [16, 20000]", options.width_px));
  subdiv::Hierarchy hierarchy(atlas.mesh, options.level);
  Positions points = hierarchy.positions(atlas.mesh.vertices, options.level);
  auto curves = subdiv::crease_polylines(hierarchy, subdiv::extract_crease_curves(hierarchy),
                                         points, options.level);
  PictureFrame frame = frame_for(points, options.width_px);
  return {std::move(hierarchy), std::move(points), std::move(curves), frame};
}

std::string region_color(const atlas::Atlas& atlas, int region_id) {
  for (const auto& r : atlas.regions)
    if (r.id == region_id) return r.color;
  return "#808080";
}

}  // namespace

PictureFrame frame_for(const Positions& points, int width_px) {
  PictureFrame frame;
  const double min_x = points.col(0).minCoeff(), max_x = points.col(0).maxCoeff();
  const double min_y = points.col(1).minCoeff(), max_y = points.col(1).maxCoeff();
  const double span_x = std::max(max_x - min_x, 1e-9), span_y = std::max(max_y - min_y, 1e-9);
  frame.scale = (width_px - 2 * frame.margin) / span_x;
  frame.min_x = min_x;
  frame.max_y = max_y;
  frame.width = width_px;
  frame.height = static_cast<int>(std::ceil(span_y * frame.scale + 2 * frame.margin));
  return frame;
}

cv::Scalar parse_color(const std::string& hex) {
  if (hex.size() != 7 || hex[0] != '#') throw Error(fmt::format("colour \"{}\" is not #rrggbb", hex));
  const unsigned long value = std::stoul(hex.substr(1), nullptr, 16);
  return {static_cast<double>(value & 0xff), static_cast<double>((value >> 8) & 0xff),
          static_cast<double>((value >> 16) & 0xff)};
}

cv::Mat render_png(const atlas::Atlas& atlas, const RenderOptions& options) {
  const Scene scene = make_scene(atlas, options);
  const PictureFrame& f = scene.frame;
  // Drawn at 4x sub-pixel precision for smooth curves.
  constexpr int kShift = 2;
  const double sub = 1 << kShift;
  auto pixel = [&](int v) {
    const cv::Point2d p = f.to_pixel(scene.points(v, 0), scene.points(v, 1));
    return cv::Point(cvRound(p.x * sub), cvRound(p.y * sub));
  };
  cv::Mat picture(f.height, f.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const subdiv::Level& level = scene.hierarchy.level(options.level);
  if (options.fill_regions) {
    for (int q = 0; q < level.num_quads(); ++q) {
      std::vector<cv::Point> corners;
      for (int c : level.quads[q]) corners.push_back(pixel(c));
      cv::fillConvexPoly(picture, corners, parse_color(region_color(atlas, level.quad_regions[q])),
                         cv::LINE_AA, kShift);
    }
  }
  if (options.draw_quads) {
    const int thickness = std::max(1, f.width / 1600);
    for (int e = 0; e < level.num_edges(); ++e)
      cv::line(picture, pixel(level.edges[e][0]), pixel(level.edges[e][1]), cv::Scalar(90, 90, 90),
               thickness, cv::LINE_AA, kShift);
  }
  if (options.draw_creases) {
    const int thickness = std::max(2, f.width / 400);
    for (const auto& curve : scene.curves) {
      std::vector<cv::Point> line;
      for (int v : curve.vertex_ids) line.push_back(pixel(v));
      cv::polylines(picture, line, curve.closed, cv::Scalar(0, 0, 0), thickness, cv::LINE_AA, kShift);
    }
  }
  if (options.draw_crease_vertices) {
    const int radius = std::max(3, f.width / 250);
    for (int v : atlas.mesh.crease_vertices)
      cv::circle(picture, pixel(v), radius * static_cast<int>(sub), cv::Scalar(0, 0, 0), cv::FILLED,
                 cv::LINE_AA, kShift);
  }
  return picture;
}

std::string render_svg(const atlas::Atlas& atlas, const RenderOptions& options) {
  const Scene scene = make_scene(atlas, options);
  const PictureFrame& f = scene.frame;
  const subdiv::Level& level = scene.hierarchy.level(options.level);
  std::ostringstream svg;
  auto xy = [&](int v) {
    const cv::Point2d p = f.to_pixel(scene.points(v, 0), scene.points(v, 1));
    return fmt::format("{:.2f},{:.2f}", p.x, p.y);
  };
  svg << fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\">\n"
      "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      f.width, f.height, f.width, f.height);
  for (int q = 0; q < level.num_quads(); ++q) {
    const auto& quad = level.quads[q];
    svg << fmt::format("<polygon points=\"{} {} {} {}\" fill=\"{}\" stroke=\"{}\" stroke-width=\"0.5\"/>\n",
                       xy(quad[0]), xy(quad[1]), xy(quad[2]), xy(quad[3]),
                       options.fill_regions ? region_color(atlas, level.quad_regions[q]) : "none",
                       options.draw_quads ? "#5a5a5a" : "none");
  }
  if (options.draw_creases)
    for (const auto& curve : scene.curves) {
      svg << (curve.closed ? "<polygon" : "<polyline") << " fill=\"none\" stroke=\"black\" stroke-width=\""
          << std::max(2, f.width / 400) << "\" points=\"";
      for (int v : curve.vertex_ids) svg << xy(v) << ' ';
      svg << "\"/>\n";
    }
  if (options.draw_crease_vertices)
    for (int v : atlas.mesh.crease_vertices) {
      const cv::Point2d p = f.to_pixel(scene.points(v, 0), scene.points(v, 1));
      svg << fmt::format("<circle cx=\"{:.2f}\" cy=\"{:.2f}\" r=\"{}\" fill=\"black\"/>\n", p.x, p.y,
                         std::max(3, f.width / 250));
    }
  svg << "</svg>\n";
  return svg.str();
}

void render_to_file(const atlas::Atlas& atlas, const RenderOptions& options,
                    const std::filesystem::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".png") {
    if (!cv::imwrite(file.string(), render_png(atlas, options)))
      throw Error(fmt::format("cannot write picture {}", file.string()));
  } else if (ext == ".svg") {
    std::ofstream out(file);
    out << render_svg(atlas, options);
    if (!out) throw Error(fmt::format("cannot write picture {}", file.string()));
  } else {
    throw Error(fmt::format("picture {} must end in .png or .svg", file.string()));
  }
}

}  // namespace geneatlas::viz
