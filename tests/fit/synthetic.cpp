#include "fit/synthetic.h"

#include <cmath>
#include <random>

#include <Eigen/LU>
#include <opencv2/imgproc.hpp>

#include "geneatlas/fit/alignment.h"
#include "geneatlas/fit/energy.h"
#include "geneatlas/subdiv/curves.h"
#include "support/shapes.h"

namespace geneatlas::test {

atlas::Atlas egg_atlas(int nx, int ny, double half_width_um, double half_height_um, double bend) {
  mesh::QuadMesh m = grid(nx, ny);
  for (int v = 0; v < m.num_vertices(); ++v) {
    // Square to disc, then an egg (taller at the posterior end) bent dorsally.
    const double u = 2.0 * m.vertices(v, 0) / nx - 1, w = 2.0 * m.vertices(v, 1) / ny - 1;
    const double dx = u * std::sqrt(1 - w * w / 2), dy = w * std::sqrt(1 - u * u / 2);
    m.vertices.row(v) << half_width_um * dx, half_height_um * (dy * (1 + 0.25 * dx) - bend * dx * dx);
  }
  const int c1 = nx / 3, c2 = 2 * nx / 3, half = ny / 2;
  for (int q = 0; q < m.num_quads(); ++q) {
    const int i = q % nx, j = q / nx;
    m.quad_regions[q] = i < c1 ? 0 : (j < half ? 1 : (i < c2 ? 2 : 3));
  }
  m.crease_vertices.clear();
  for (int j = 0; j < ny; ++j) m.crease_edges.push_back({grid_vertex(nx, c1, j), grid_vertex(nx, c1, j + 1)});
  for (int i = c1; i < nx; ++i) m.crease_edges.push_back({grid_vertex(nx, i, half), grid_vertex(nx, i + 1, half)});
  for (int j = half; j < ny; ++j) m.crease_edges.push_back({grid_vertex(nx, c2, j), grid_vertex(nx, c2, j + 1)});
  m.crease_vertices = {grid_vertex(nx, c1, 0), grid_vertex(nx, c1, ny), grid_vertex(nx, c1, half),
                       grid_vertex(nx, nx, half), grid_vertex(nx, c2, half), grid_vertex(nx, c2, ny)};
  return as_atlas(std::move(m), "egg");
}

viz::PixelMap pose(double degrees, double um_per_px, bool mirrored, const Vec2& centre, const Vec2& atlas_centre) {
  const double a = degrees * M_PI / 180;
  Eigen::Matrix2d screen_rotation;  // counter-clockwise on screen = clockwise in y-down coordinates
  screen_rotation << std::cos(a), std::sin(a), -std::sin(a), std::cos(a);
  viz::PixelMap map;
  map.linear = screen_rotation * Eigen::Vector2d(mirrored ? -1 : 1, -1).asDiagonal() / um_per_px;
  map.offset = centre - map.linear * atlas_centre;
  return map;
}

Vec2 bounding_box_centre(const atlas::Atlas& atlas) {
  const Positions& v = atlas.mesh.vertices;
  return 0.5 * (v.colwise().minCoeff() + v.colwise().maxCoeff()).transpose();
}

SyntheticCase make_case(const atlas::Atlas& atlas, const viz::PixelMap& affine, double amplitude_px,
                        cv::Size size, int truth_level, double noise_px, unsigned seed) {
  const subdiv::Hierarchy hierarchy(atlas.mesh, truth_level);
  Positions level = viz::to_pixels(hierarchy.positions(atlas.mesh.vertices, truth_level), affine);
  const Eigen::RowVector2d low = level.colwise().minCoeff(), high = level.colwise().maxCoeff();
  const Eigen::RowVector2d centre = (low + high) / 2, half = (high - low) / 2;
  for (Eigen::Index v = 0; v < level.rows(); ++v) {
    const double u = (level(v, 0) - centre.x()) / half.x(), w = (level(v, 1) - centre.y()) / half.y();
    level(v, 0) += amplitude_px * std::sin(M_PI * w) * std::cos(M_PI * u / 2);
    level(v, 1) += amplitude_px * 0.8 * std::sin(M_PI * u);
  }
  SyntheticCase out;
  std::vector<int> region_ids;
  for (const atlas::Region& region : atlas.regions) region_ids.push_back(region.id);
  const subdiv::Level& fine = hierarchy.level(truth_level);
  out.true_labels = viz::rasterize_regions(fine, level, region_ids, size);
  out.image.tissue_mask = out.true_labels != 0;

  const auto curves = subdiv::extract_crease_curves(hierarchy);
  const auto loops = fit::outline_loops(hierarchy, curves, truth_level);
  const fit::CurveVertices outline = fit::loop_vertices(loops);
  const double orientation = affine.linear.determinant() < 0 ? -1.0 : 1.0;
  out.image.boundary_normals = fit::curve_normals(outline, level, orientation);
  out.image.boundary_points.resize(outline.size(), 2);
  std::mt19937 random(seed);
  std::normal_distribution<double> noise(0.0, noise_px);
  for (int i = 0; i < outline.size(); ++i)
    out.image.boundary_points.row(i) =
        level.row(outline.ids[i]) + (noise_px > 0 ? noise(random) : 0.0) * out.image.boundary_normals.row(i);
  std::vector<Eigen::RowVector2d> edge_points, edge_normals;
  for (const subdiv::CurvePolyline& line : subdiv::crease_polylines(hierarchy, curves, level, truth_level))
    if (line.right_region >= 0)
      for (Eigen::Index i = 0; i < line.points.rows(); ++i)
        edge_points.push_back(line.points.row(i)), edge_normals.push_back(line.normals.row(i));
  out.image.edge_points.resize(edge_points.size(), 2);
  out.image.edge_normals.resize(edge_points.size(), 2);
  for (std::size_t i = 0; i < edge_points.size(); ++i)
    out.image.edge_points.row(i) = edge_points[i], out.image.edge_normals.row(i) = edge_normals[i];
  out.image.pixel_size_um = 1.0 / std::sqrt(std::abs(affine.linear.determinant()));
  return out;
}

void contour_boundary(const cv::Mat& mask, Positions& points, Positions& normals) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::vector<Eigen::RowVector2d> p, n;
  for (const std::vector<cv::Point>& contour : contours) {
    const int size = static_cast<int>(contour.size());
    if (size < 20) continue;
    auto at = [&](int i) {
      const cv::Point& c = contour[((i % size) + size) % size];
      return Eigen::RowVector2d(c.x + 0.5, c.y + 0.5);
    };
    double twice_area = 0;
    for (int i = 0; i < size; ++i) twice_area += at(i).x() * at(i + 1).y() - at(i + 1).x() * at(i).y();
    const double outward = twice_area > 0 ? 1.0 : -1.0;  // right-hand normals of a positive loop point out
    for (int i = 0; i < size; ++i) {
      Eigen::RowVector2d mean = Eigen::RowVector2d::Zero();
      for (int d = -3; d <= 3; ++d) mean += at(i + d) / 7.0;
      const Eigen::RowVector2d chord = at(i + 6) - at(i - 6);
      const Eigen::RowVector2d normal = outward * Eigen::RowVector2d(chord.y(), -chord.x()).normalized();
      p.push_back(mean + 0.5 * normal);
      n.push_back(normal);
    }
  }
  points.resize(p.size(), 2);
  normals.resize(p.size(), 2);
  for (std::size_t i = 0; i < p.size(); ++i) points.row(i) = p[i], normals.row(i) = n[i];
}

double mean_dice(const cv::Mat& labels_a, const cv::Mat& labels_b, int num_regions) {
  double sum = 0;
  for (int r = 1; r <= num_regions; ++r) sum += viz::dice(labels_a, labels_b, r);
  return sum / num_regions;
}

}  // namespace geneatlas::test
