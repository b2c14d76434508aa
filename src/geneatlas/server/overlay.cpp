#include "geneatlas/server/overlay.h"

#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geneatlas/server/http_error.h"

namespace geneatlas::server {
namespace {

constexpr int kShift = 4;  // sub-pixel bits for cv::polylines

cv::Point fixed_point(double x, double y) {
  return {static_cast<int>(std::lround(x * (1 << kShift))), static_cast<int>(std::lround(y * (1 << kShift)))};
}

}  // namespace

std::string overlay_png(const SectionView& section, const cv::Mat& pixels, const Positions& fitted, int max_width) {
  cv::Mat picture;
  if (pixels.channels() == 1) cv::cvtColor(pixels, picture, cv::COLOR_GRAY2BGR);
  else picture = pixels.clone();
  const double scale = picture.cols > max_width ? static_cast<double>(max_width) / picture.cols : 1.0;
  if (scale < 1) cv::resize(picture, picture, cv::Size(), scale, scale, cv::INTER_AREA);
  const Positions control_points = fitted * scale;
  const int thickness = std::max(1, picture.cols / 600);
  for (const auto& corners : section.quads_of(control_points, std::min(3, section.max_mesh_level()))) {
    std::vector<cv::Point> line;
    for (const Vec2& c : corners) line.push_back(fixed_point(c.x(), c.y()));
    cv::polylines(picture, line, true, cv::Scalar(150, 150, 150), 1, cv::LINE_AA, kShift);
  }
  for (const auto& curve : section.curves_of(control_points, std::min(4, section.max_mesh_level()))) {
    std::vector<cv::Point> line;
    for (Eigen::Index i = 0; i < curve.points.rows(); ++i) line.push_back(fixed_point(curve.points(i, 0), curve.points(i, 1)));
    const cv::Scalar colour = curve.right_region < 0 ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 220, 255);
    cv::polylines(picture, line, curve.closed, colour, 2 * thickness, cv::LINE_AA, kShift);
  }
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", picture, png)) throw Error("cannot encode the overlay picture as PNG");
  return {png.begin(), png.end()};
}

Positions parse_corrected_fit(const nlohmann::json& body, const SectionView& section, int width, int height,
                              const Positions& fitted) {
  if (!body.is_object() || !body.contains("control_points") || !body["control_points"].is_array())
    throw bad_request("the corrected fit must be {\"control_points\": [x0, y0, x1, y1, ...]} in image pixels");
  for (const auto& [key, value] : body.items())
    if (key != "control_points") throw bad_request(fmt::format("corrected fit: unknown key \"{}\"", key.substr(0, 40)));
  const auto& flat = body["control_points"];
  const int n = section.atlas().mesh.num_vertices();
  if (flat.size() != static_cast<std::size_t>(2 * n))
    throw bad_request(fmt::format("control_points has {} numbers; section {} needs {} ({} points)", flat.size(),
                                  section.atlas().section, 2 * n, n));
  Positions points(n, 2);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 2; ++d) {
      const auto& value = flat[2 * i + d];
      if (!value.is_number() || !std::isfinite(value.get<double>()))
        throw bad_request(fmt::format("control_points[{}] is not a finite number", 2 * i + d));
      points(i, d) = value.get<double>();
    }
    if (points(i, 0) < 0 || points(i, 0) > width || points(i, 1) < 0 || points(i, 1) > height)
      throw bad_request(fmt::format("control point {} ({:.1f}, {:.1f}) lies outside the {} x {} image", i, points(i, 0),
                                    points(i, 1), width, height));
  }
  const auto& quads = section.atlas().mesh.quads;
  for (std::size_t q = 0; q < quads.size(); ++q) {
    const auto area = [&](const Positions& p) {
      const auto corner = [&](int i) -> Vec2 { return p.row(quads[q][i]).transpose(); };
      return signed_quad_area(corner(0), corner(1), corner(2), corner(3));
    };
    if ((area(points) > 0) != (area(fitted) > 0))
      throw bad_request(fmt::format("the corrected mesh folds: level-0 quad {} is turned over", q));
  }
  return points;
}

}  // namespace geneatlas::server
