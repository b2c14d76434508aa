#include "geneatlas/fit/fitter.h"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SVD>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::fit {

namespace {

using ColMatrix = Eigen::SparseMatrix<double>;
using Clock = std::chrono::steady_clock;

double milliseconds_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Rows of S for `ids`, with x and y interleaved: row 2i (2i+1) maps the unknowns
// (x0 y0 x1 y1 ...) to the x (y) coordinate of vertex ids[i].
ColMatrix interleaved_rows(const SparseMatrix& s, const std::vector<int>& ids) {
  std::vector<Eigen::Triplet<double>> triplets;
  for (std::size_t i = 0; i < ids.size(); ++i)
    for (SparseMatrix::InnerIterator it(s, ids[i]); it; ++it)
      for (int c = 0; c < 2; ++c)
        triplets.emplace_back(static_cast<int>(2 * i + c), static_cast<int>(2 * it.col() + c), it.value());
  ColMatrix rows(static_cast<int>(2 * ids.size()), 2 * s.cols());
  rows.setFromTriplets(triplets.begin(), triplets.end());
  return rows;
}

// A (x) I_2 in the interleaved unknowns.
ColMatrix kron_identity2(const ColMatrix& a) {
  std::vector<Eigen::Triplet<double>> triplets;
  for (int col = 0; col < a.outerSize(); ++col)
    for (ColMatrix::InnerIterator it(a, col); it; ++it)
      for (int c = 0; c < 2; ++c)
        triplets.emplace_back(static_cast<int>(2 * it.row() + c), 2 * col + c, it.value());
  ColMatrix out(2 * a.rows(), 2 * a.cols());
  out.setFromTriplets(triplets.begin(), triplets.end());
  return out;
}

// The vertices of the internal crease curves, and the curve of each.
CurveVertices internal_vertices(const subdiv::Hierarchy& hierarchy, const std::vector<subdiv::CreaseCurve>& curves,
                                int k, std::vector<int>& curve_of) {
  CurveVertices out;
  for (std::size_t c = 0; c < curves.size(); ++c) {
    const subdiv::CreaseCurve& curve = curves[c];
    if (curve.on_outer_boundary()) continue;
    const std::vector<int> ids = subdiv::curve_vertex_ids(hierarchy, curve, k);
    const int n = static_cast<int>(ids.size());
    for (int i = 0; i < n; ++i) {
      out.ids.push_back(ids[i]);
      out.prev.push_back(ids[curve.closed ? (i + n - 1) % n : std::max(i - 1, 0)]);
      out.next.push_back(ids[curve.closed ? (i + 1) % n : std::min(i + 1, n - 1)]);
      curve_of.push_back(static_cast<int>(c));
    }
  }
  return out;
}

Positions gather(const Positions& positions, const std::vector<int>& ids) {
  Positions out(ids.size(), 2);
  for (std::size_t i = 0; i < ids.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = positions.row(ids[i]);
  return out;
}

Eigen::Map<Eigen::VectorXd> as_vector(Positions& p) { return {p.data(), p.size()}; }

// The fit term's normal equations, H_f z = g_f, for one set of matches.
struct FitSystem {
  ColMatrix hessian;
  Eigen::VectorXd rhs;
  double total_weight = 0;
};

FitSystem fit_system(const FitQuadratic& q, const ColMatrix& rows, double weight) {
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::VectorXd g(rows.rows());
  for (std::size_t v = 0; v < q.blocks.size(); ++v) {
    const int r = static_cast<int>(2 * v);
    for (int a = 0; a < 2; ++a) {
      g(r + a) = q.linear[v](a);
      for (int b = 0; b < 2; ++b)
        if (q.blocks[v](a, b) != 0) triplets.emplace_back(r + a, r + b, q.blocks[v](a, b));
    }
  }
  ColMatrix blocks(rows.rows(), rows.rows());
  blocks.setFromTriplets(triplets.begin(), triplets.end());
  FitSystem out;
  out.hessian = weight * ColMatrix(rows.transpose() * (blocks * rows));
  out.rhs = weight * (rows.transpose() * g);
  out.total_weight = weight * q.total_weight;
  return out;
}

}  // namespace

Fitter::Fitter(atlas::Atlas atlas, FitOptions options)
    : atlas_(std::move(atlas)), options_(options), hierarchy_(atlas_.mesh, options.level) {
  const int k = options_.level;
  curves_ = subdiv::extract_crease_curves(hierarchy_);
  subdivision_ = hierarchy_.subdivision_matrix(k);
  atlas_level_ = subdivision_ * atlas_.mesh.vertices;
  const subdiv::Level& level = hierarchy_.level(k);
  atlas_moments_ = quad_moments(level, atlas_level_);
  // Outer loops only (counter-clockwise in the atlas frame): the image analysis fills holes
  // in the tissue mask and gives no boundary points around them.
  for (std::vector<int>& loop : outline_loops(hierarchy_, curves_, k)) {
    double twice_area = 0;
    for (std::size_t i = 0; i < loop.size(); ++i) {
      const auto a = atlas_level_.row(loop[i]), b = atlas_level_.row(loop[(i + 1) % loop.size()]);
      twice_area += a.x() * b.y() - b.x() * a.y();
    }
    if (twice_area > 0) outline_.push_back(std::move(loop));
  }
  if (outline_.empty()) throw Error(fmt::format("atlas '{}': no outer boundary curve", atlas_.name));
  outer_ = loop_vertices(outline_);
}

const Fitter::LocalOperators& Fitter::local_operators() const {
  std::call_once(local_->once, [this] {
    const int k = options_.level;
    const subdiv::Level& level = hierarchy_.level(k);
    auto ops = std::make_unique<LocalOperators>();
    ops->internal = internal_vertices(hierarchy_, curves_, k, ops->internal_curve);
    ops->outer_rows = interleaved_rows(subdivision_, outer_.ids);
    ops->internal_rows = interleaved_rows(subdivision_, ops->internal.ids);
    const ColMatrix ds = ColMatrix(deformation_operator(level, atlas_level_)) * ColMatrix(subdivision_);
    // 4^-k as in the paper, and per level-0 quad so the weight does not depend on the atlas's resolution.
    ops->deformation_normal = std::pow(4.0, -k) / atlas_.mesh.num_quads() * kron_identity2(ColMatrix(ds.transpose() * ds));
    ops->triangle_signs.reserve(2 * level.num_quads());
    for (int q = 0; q < level.num_quads(); ++q) {
      const auto c = hierarchy_.quad_corners(atlas_level_, k, q);
      ops->triangle_signs.push_back(cross(c[0], c[1], c[2]) > 0 ? 1 : -1);
      ops->triangle_signs.push_back(cross(c[0], c[2], c[3]) > 0 ? 1 : -1);
    }
    local_->operators = std::move(ops);
  });
  return *local_->operators;
}

Positions Fitter::level_positions(const FitResult& result) const { return subdivision_ * result.vertices; }

cv::Mat Fitter::outline_mask(const FitResult& result) const {
  return rasterize_outline(outline_, level_positions(result), result.image_size);
}

double Fitter::deformation_energy(const FitResult& result) const {
  // The aligned mesh's areas are the atlas's times |det|, so its eq. 2 coefficients are
  // the atlas's divided by |det|.
  Positions x = result.vertices;
  const auto z = as_vector(x);
  const double det = result.affine.linear.determinant();
  return z.dot(local_operators().deformation_normal * z) * atlas_.mesh.num_quads() / (det * det);
}

viz::PixelMap Fitter::refine_affine(const FitImage& image, viz::PixelMap map, double tissue_area, int iterations) const {
  const viz::PixelMap start = map;
  const MatchOptions match{options_.normal_cone_degrees, options_.search_radius_fraction * image.tissue_mask.cols, false};
  const double min_distance = options_.outlier_floor_fraction * std::sqrt(tissue_area);
  // Atlas coordinates relative to the centroid, in units of the atlas's size, keep the
  // 6 x 6 normal equations well conditioned.
  const Vec2 centre = atlas_moments_.centroid;
  const double unit = std::sqrt(atlas_moments_.area);
  const Positions outer_atlas = gather(atlas_level_, outer_.ids);
  constexpr int kMinMatches = 10;
  constexpr double kConvergencePx = 0.5;
  for (int iteration = 0; iteration < iterations; ++iteration) {
    const Positions level = viz::to_pixels(atlas_level_, map);
    const Positions outer = gather(level, outer_.ids);
    const double det = map.linear.determinant();
    const std::vector<Correspondence> matches =
        reject_outliers(match_points(image.boundary_points, image.boundary_normals, outer,
                                     curve_normals(outer_, level, det < 0 ? -1.0 : 1.0), match),
                        image.boundary_points, image.boundary_normals, outer, options_.outlier_factor, min_distance);
    if (static_cast<int>(matches.size()) < kMinMatches) break;
    // Unknowns (A / unit, A c + t): residual n . (b - A (a - c) - (A c + t)).
    Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
    for (const Correspondence& m : matches) {
      const Vec2 n = image.boundary_normals.row(m.point).transpose();
      const Vec2 a = (outer_atlas.row(m.vertex).transpose() - centre) / unit;
      Eigen::Matrix<double, 6, 1> row;
      row << n.x() * a.x(), n.x() * a.y(), n.y() * a.x(), n.y() * a.y(), n.x(), n.y();
      normal += m.weight * row * row.transpose();
      rhs += m.weight * n.dot(image.boundary_points.row(m.point).transpose()) * row;
    }
    const Eigen::Matrix<double, 6, 1> theta = normal.ldlt().solve(rhs);
    if (!theta.allFinite()) break;
    viz::PixelMap next;
    next.linear << theta(0), theta(1), theta(2), theta(3);
    next.linear /= unit;
    next.offset = Vec2(theta(4), theta(5)) - next.linear * centre;
    // A step that flips or collapses the map, or turns it far from its PCA start (toward
    // another candidate's pose), is no refinement of this candidate.
    if (!(next.linear.determinant() * det > 0)) break;
    if ((next.linear - start.linear).norm() > options_.affine_max_change * start.linear.norm()) break;
    const double moved = (viz::to_pixels(outer_atlas, next) - outer).rowwise().norm().maxCoeff();
    map = next;
    if (moved < kConvergencePx) break;
  }
  return map;
}

bool Fitter::folded(const LocalOperators& local, const Positions& level_positions, double orientation) const {
  const int k = options_.level;
  for (int q = 0; q < hierarchy_.level(k).num_quads(); ++q) {
    const auto c = hierarchy_.quad_corners(level_positions, k, q);
    if (orientation * cross(c[0], c[1], c[2]) * local.triangle_signs[2 * q] <= 0) return true;
    if (orientation * cross(c[0], c[2], c[3]) * local.triangle_signs[2 * q + 1] <= 0) return true;
  }
  return false;
}

Fitter::InteriorTargets Fitter::interior_targets(const LocalOperators& local, const TintImage& tint,
                                                 const Positions& level, double um_to_px,
                                                 InteriorEvidence& evidence) const {
  const CurveVertices& internal = local.internal;
  evidence = {};
  InteriorTargets out;
  const int n = internal.size();
  const double step = tint.step;  // profile spacing: one tint pixel
  const int reach = static_cast<int>(std::ceil(options_.interior_search_um * um_to_px / step));
  const int window = std::max(1, static_cast<int>(std::lround(options_.interior_window_um * um_to_px / step)));
  const int half = reach + window;
  const Positions positions = gather(level, internal.ids);
  const Positions normals = curve_normals(internal, level, 1.0);
  // Profile of vertex v: tint at p + (k - half) step n, k = 0 .. 2 half; NaN off the tissue.
  const int length = 2 * half + 1;
  std::vector<float> profiles(static_cast<std::size_t>(n) * length);
  for (int v = 0; v < n; ++v)
    for (int k = 0; k < length; ++k) {
      const double s = (k - half) * step;
      profiles[static_cast<std::size_t>(v) * length + k] =
          tint.at(positions(v, 0) + s * normals(v, 0), positions(v, 1) + s * normals(v, 1));
    }
  // Step at offset t (profile index): mean over [t - w, t) minus mean over (t, t + w].
  auto step_at = [&](int v, int t, int w = 0) {
    const int window_here = w > 0 ? w : window;
    const float* f = &profiles[static_cast<std::size_t>(v) * length];
    double before = 0, after = 0;
    int nb = 0, na = 0;
    for (int i = t - window_here; i < t; ++i)
      if (!std::isnan(f[i])) before += f[i], ++nb;
    for (int i = t + 1; i <= t + window_here; ++i)
      if (!std::isnan(f[i])) after += f[i], ++na;
    return nb * 2 >= window_here && na * 2 >= window_here ? before / nb - after / na
                                                          : std::numeric_limits<double>::quiet_NaN();
  };
  // Each curve's step between its two regions, from the means over the whole search range
  // on either side (so that a curve that is off by up to half the range still shows its
  // sign), and the tissue's level.
  std::vector<std::vector<double>> curve_steps(curves_.size());
  std::vector<float> levels;
  for (int v = 0; v < n; ++v) {
    const double d = normals.row(v).squaredNorm() > 0 ? step_at(v, half, half) : std::numeric_limits<double>::quiet_NaN();
    if (!std::isnan(d)) curve_steps[local.internal_curve[v]].push_back(d);
    const float centre = profiles[static_cast<std::size_t>(v) * length + half];
    if (!std::isnan(centre)) levels.push_back(centre);
  }
  if (levels.empty()) {
    evidence.note = "no tint along the internal crease curves";
    return out;
  }
  std::nth_element(levels.begin(), levels.begin() + levels.size() / 2, levels.end());
  const double tissue_level = std::max(1e-4, static_cast<double>(levels[levels.size() / 2]));
  constexpr int kMinCurveVertices = 3;
  std::vector<double> curve_contrast(curves_.size(), 0), contrasts;
  for (std::size_t c = 0; c < curves_.size(); ++c) {
    std::vector<double>& d = curve_steps[c];
    if (static_cast<int>(d.size()) < kMinCurveVertices) continue;
    ++evidence.curves;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    const double median = d[d.size() / 2];
    if (std::abs(median) < options_.interior_min_contrast * tissue_level) continue;
    ++evidence.visible_curves;
    curve_contrast[c] = median;
    contrasts.push_back(std::abs(median) / tissue_level);
  }
  if (!contrasts.empty()) {
    std::nth_element(contrasts.begin(), contrasts.begin() + contrasts.size() / 2, contrasts.end());
    evidence.median_contrast = contrasts[contrasts.size() / 2];
  }
  // Each vertex of a visible curve: the offset along its normal, within the search range,
  // of the strongest step of its curve's sign that is at least half the curve's step,
  // accepted when the tint's gradient there lies within the normal cone.
  const double min_cos = std::cos(options_.normal_cone_degrees * M_PI / 180);
  std::vector<Vec2> points, data_normals;
  for (int v = 0; v < n; ++v) {
    const double contrast = curve_contrast[local.internal_curve[v]];
    if (contrast == 0 || normals.row(v).squaredNorm() == 0) continue;
    const double sign = contrast > 0 ? 1 : -1;
    double best = 0.5 * std::abs(contrast);
    int best_t = -1;
    for (int t = half - reach; t <= half + reach; ++t) {
      const double d = sign * step_at(v, t);
      if (d > best) best = d, best_t = t;
    }
    if (best_t < 0) continue;
    const Vec2 p = positions.row(v).transpose(), nv = normals.row(v).transpose();
    const Vec2 b = p + (best_t - half) * step * nv;
    // The tint's gradient points to the darker side; the step's sign says that side is -n.
    const Vec2 gradient(tint.at(b.x() + step, b.y()) - tint.at(b.x() - step, b.y()),
                        tint.at(b.x(), b.y() + step) - tint.at(b.x(), b.y() - step));
    if (!gradient.allFinite() || gradient.squaredNorm() == 0) continue;
    const Vec2 edge_normal = -sign * gradient.normalized();
    const double c = edge_normal.dot(nv);
    if (c < min_cos) continue;
    out.matches.push_back({static_cast<int>(points.size()), v, 2 * c * c - 1});
    points.push_back(b);
    data_normals.push_back(edge_normal);
  }
  out.points.resize(static_cast<Eigen::Index>(points.size()), 2);
  out.normals.resize(static_cast<Eigen::Index>(points.size()), 2);
  for (std::size_t i = 0; i < points.size(); ++i) {
    out.points.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
    out.normals.row(static_cast<Eigen::Index>(i)) = data_normals[i].transpose();
  }
  evidence.matched = static_cast<int>(out.matches.size());
  return out;
}

void Fitter::local_fit(const FitImage& image, double tissue_area, FitResult& result) const {
  const LocalOperators& local = local_operators();
  const Eigen::Index n = 2 * result.vertices.rows();
  const double det = result.affine.linear.determinant();
  const double orientation = det < 0 ? -1.0 : 1.0;
  // Dimensionless energies (FitOptions::deformation_weight); l^2 = tissue area.
  double deformation_scale = options_.deformation_weight * tissue_area / (det * det);
  const double anchor = options_.anchor_weight / (result.vertices.rows() * tissue_area);

  Positions aligned = result.vertices;
  Positions x = aligned;
  Positions level = subdivision_ * x;
  ColMatrix identity(n, n);
  identity.setIdentity();
  Eigen::ConjugateGradient<ColMatrix, Eigen::Lower | Eigen::Upper> solver;
  solver.setTolerance(1e-10);
  solver.setMaxIterations(static_cast<int>(10 * n));

  MatchOptions outer_match{options_.normal_cone_degrees, options_.search_radius_fraction * image.tissue_mask.cols, false};
  const double min_distance = options_.outlier_floor_fraction * std::sqrt(tissue_area);
  MatchOptions internal_match = outer_match;
  internal_match.either_sign = true;
  const bool use_internal = options_.internal_weight > 0 && image.edge_points.rows() > 0 && local.internal.size() > 0;
  const bool use_interior = options_.interior_weight > 0 && !image.tint.empty() && local.internal.size() > 0;
  const double um_to_px = std::sqrt(std::abs(det));
  if (!use_interior)
    result.interior.note = options_.interior_weight > 0 && local.internal.size() > 0 ? "no tint image" : "interior term off";

  for (int iteration = 0; iteration < options_.max_iterations; ++iteration) {
    const Positions outer_positions = gather(level, outer_.ids);
    const std::vector<Correspondence> outer_matches = reject_outliers(
        match_points(image.boundary_points, image.boundary_normals, outer_positions,
                     curve_normals(outer_, level, orientation), outer_match),
        image.boundary_points, image.boundary_normals, outer_positions, options_.outlier_factor, min_distance);
    FitSystem system = fit_system(fit_quadratic(outer_matches, image.boundary_points, image.boundary_normals,
                                                outer_.size()),
                                  local.outer_rows, 1.0);
    result.matched_points = static_cast<int>(outer_matches.size());
    if (use_internal) {
      const Positions internal_positions = gather(level, local.internal.ids);
      const std::vector<Correspondence> internal_matches = reject_outliers(
          match_points(image.edge_points, image.edge_normals, internal_positions,
                       curve_normals(local.internal, level, 1.0), internal_match),
          image.edge_points, image.edge_normals, internal_positions, options_.outlier_factor, min_distance);
      const FitSystem internal = fit_system(
          fit_quadratic(internal_matches, image.edge_points, image.edge_normals, local.internal.size()),
          local.internal_rows, options_.internal_weight);
      system.hessian += internal.hessian;
      system.rhs += internal.rhs;
      system.total_weight += internal.total_weight;
    }
    if (use_interior) {
      const InteriorTargets interior = interior_targets(local, image.tint, level, um_to_px, result.interior);
      const std::vector<Correspondence> kept =
          reject_outliers(interior.matches, interior.points, interior.normals, gather(level, local.internal.ids),
                          options_.outlier_factor, min_distance);
      result.interior.matched = static_cast<int>(kept.size());
      result.interior.used = result.interior.matched >= options_.interior_min_matches;
      if (result.interior.used) {
        const FitSystem term = fit_system(fit_quadratic(kept, interior.points, interior.normals, local.internal.size()),
                                          local.internal_rows, options_.interior_weight);
        system.hessian += term.hessian;
        system.rhs += term.rhs;
        system.total_weight += term.total_weight;
      } else if (result.interior.note.empty()) {
        result.interior.note = fmt::format(
            "no anatomy visible: {} of {} internal curves show a tint step, {} vertices matched (fewer than {}); outline fit only",
            result.interior.visible_curves, result.interior.curves, result.interior.matched, options_.interior_min_matches);
      }
    }
    if (!(system.total_weight > 0)) {
      result.flagged = true;
      result.reasons.push_back("no boundary point matched the aligned atlas outline");
      break;
    }
    const double fit_scale = 1.0 / (system.total_weight * tissue_area);
    const Eigen::VectorXd rhs = fit_scale * system.rhs + anchor * as_vector(aligned);

    Positions next = x;
    Positions next_level;
    bool accepted = false;
    for (int attempt = 0; attempt < 8 && !accepted; ++attempt) {
      const ColMatrix hessian = fit_scale * system.hessian + deformation_scale * local.deformation_normal + anchor * identity;
      solver.compute(hessian);
      as_vector(next) = solver.solveWithGuess(rhs, as_vector(x));
      next_level = subdivision_ * next;
      accepted = solver.info() == Eigen::Success && next.allFinite() && !folded(local, next_level, orientation);
      if (!accepted) deformation_scale *= 4;  // stiffer until the step keeps every quad's orientation
    }
    if (!accepted) {
      result.flagged = true;
      result.reasons.push_back(fmt::format("local fit stopped at iteration {}: every step folded the mesh", iteration + 1));
      break;
    }
    const double moved = (next_level - level).rowwise().norm().maxCoeff();
    x = next;
    level = next_level;
    result.iterations = iteration + 1;
    if (moved < options_.convergence_px) break;
  }
  result.vertices = x;
  result.deformation_weight = deformation_scale * det * det / tissue_area;
  result.error = overlap_error(rasterize_outline(outline_, level, result.image_size), image.tissue_mask);
}

FitResult Fitter::finish(FitResult result, Clock::time_point start) const {
  if (result.error > options_.flag_error) {
    result.flagged = true;
    result.reasons.push_back(fmt::format("error {:.1f}% is above {:.1f}%", 100 * result.error, 100 * options_.flag_error));
  }
  result.timings.total_ms = milliseconds_since(start);
  return result;
}

bool Fitter::align_into(const FitImage& image, int affine_iterations, int refined_candidates, FitResult& result,
                        int& tissue_area) const {
  const Clock::time_point start = Clock::now();
  const cv::Mat& mask = image.tissue_mask;
  if (mask.empty() || mask.type() != CV_8U) throw Error("fit: the tissue mask must be a non-empty CV_8U image");
  if (image.boundary_points.rows() != image.boundary_normals.rows())
    throw Error(fmt::format("fit: {} boundary points but {} normals", image.boundary_points.rows(),
                            image.boundary_normals.rows()));
  if (image.edge_points.rows() != image.edge_normals.rows())
    throw Error(fmt::format("fit: {} edge points but {} normals", image.edge_points.rows(), image.edge_normals.rows()));

  result.section = atlas_.section;
  result.atlas_name = atlas_.name;
  result.plane = atlas_.plane;
  result.plane_index = atlas_.plane_index;
  result.level = options_.level;
  result.image_size = mask.size();
  result.deformation_weight = options_.deformation_weight;
  // Fallback map: the atlas at the nominal pixel size, centred in the image.
  result.affine = viz::PixelMap::uniform(image.pixel_size_um, Vec2::Zero());
  result.affine.offset = Vec2(mask.cols / 2.0, mask.rows / 2.0) - result.affine.linear * atlas_moments_.centroid;
  result.vertices = viz::to_pixels(atlas_.mesh.vertices, result.affine);

  tissue_area = cv::countNonZero(mask);
  constexpr int kMinTissuePixels = 100;
  if (tissue_area < kMinTissuePixels) {
    result.reasons.push_back(fmt::format("tissue mask has {} pixels (fewer than {})", tissue_area, kMinTissuePixels));
    result.flagged = true;
    result.error_affine = result.error = 1;
    return false;
  }
  std::vector<viz::PixelMap> candidates;
  try {
    candidates = alignment_candidates(atlas_moments_, mask_moments(mask), options_.round_axis_ratio);
  } catch (const Error& e) {
    result.reasons.push_back(e.what());
    result.flagged = true;
    result.error_affine = result.error = overlap_error(outline_mask(result), mask);
    return false;
  }
  // Each candidate refined by the robust affine fit, then judged by the trimmed distance
  // of its outline to the boundary points (the overlap error when there are none).
  const bool have_points = image.boundary_points.rows() > 0;
  const auto affine_error = [&](const viz::PixelMap& map) {
    return overlap_error(rasterize_outline(outline_, viz::to_pixels(atlas_level_, map), mask.size()), mask);
  };
  const auto score = [&](const viz::PixelMap& map) {
    return have_points ? trimmed_outline_distance(image.boundary_points, outline_, viz::to_pixels(atlas_level_, map),
                                                  options_.candidate_keep)
                       : affine_error(map);
  };
  if (refined_candidates > 0 && candidates.size() > static_cast<std::size_t>(refined_candidates)) {
    std::vector<std::pair<double, std::size_t>> unrefined;
    for (std::size_t c = 0; c < candidates.size(); ++c) unrefined.push_back({score(candidates[c]), c});
    std::stable_sort(unrefined.begin(), unrefined.end());
    std::vector<viz::PixelMap> nearest;
    for (std::size_t r = 0; r < static_cast<std::size_t>(refined_candidates); ++r) nearest.push_back(candidates[unrefined[r].second]);
    candidates = std::move(nearest);
  }
  double best_score = std::numeric_limits<double>::max();
  for (const viz::PixelMap& pca : candidates) {
    const viz::PixelMap candidate =
        refine_affine(image, pca, tissue_area, affine_iterations >= 0 ? affine_iterations : options_.affine_iterations);
    if (const double s = score(candidate); s < best_score) best_score = s, result.affine = candidate;
  }
  result.error_affine = affine_error(result.affine);
  result.vertices = viz::to_pixels(atlas_.mesh.vertices, result.affine);
  result.error = result.error_affine;
  // Scales along the principal axes, relative to the nominal pixel size: far from 1, or far
  // from each other, means the tissue is not the section's shape (a piece missing, two
  // sections, the wrong pixel size), which the local fit would hide by squashing the atlas.
  const Eigen::Vector2d axis_scales =
      Eigen::JacobiSVD<Eigen::Matrix2d>(result.affine.linear).singularValues() * image.pixel_size_um;
  for (int axis = 0; axis < 2; ++axis)
    if (axis_scales(axis) > options_.flag_scale_ratio || axis_scales(axis) < 1 / options_.flag_scale_ratio) {
      result.flagged = true;
      result.reasons.push_back(fmt::format("the atlas was scaled by {:.2f} along a principal axis (nominal {:.3g} um per pixel)",
                                           axis_scales(axis), image.pixel_size_um));
    }
  if (result.error_affine > options_.flag_affine_error) {
    result.flagged = true;
    result.reasons.push_back(fmt::format("affine error {:.1f}% is above {:.1f}%: the tissue is not the section's shape",
                                         100 * result.error_affine, 100 * options_.flag_affine_error));
  }
  if (axis_scales(0) > options_.flag_anisotropy * axis_scales(1)) {
    result.flagged = true;
    result.reasons.push_back(fmt::format("the atlas was stretched {:.2f} times more along one axis than the other",
                                         axis_scales(0) / axis_scales(1)));
  }
  result.timings.affine_ms = milliseconds_since(start);
  return true;
}

FitResult Fitter::align(const FitImage& image, int affine_iterations, int refined_candidates) const {
  const Clock::time_point start = Clock::now();
  FitResult result;
  int tissue_area = 0;
  align_into(image, affine_iterations, refined_candidates, result, tissue_area);
  return finish(std::move(result), start);
}

FitResult Fitter::fit(const FitImage& image) const {
  const Clock::time_point start = Clock::now();
  FitResult result;
  int tissue_area = 0;
  if (!align_into(image, -1, 0, result, tissue_area)) return finish(std::move(result), start);

  constexpr int kMinBoundaryPoints = 10;
  if (options_.local_fit) {
    if (image.boundary_points.rows() < kMinBoundaryPoints) {
      result.flagged = true;
      result.reasons.push_back(fmt::format("{} boundary points (fewer than {}): no local fit",
                                           image.boundary_points.rows(), kMinBoundaryPoints));
    } else {
      const Clock::time_point local_start = Clock::now();
      const FitResult aligned = result;
      local_fit(image, tissue_area, result);
      // The interior term may trade a little of the outline for the inside (0.5% of the area).
      constexpr double kInteriorAllowance = 0.005;
      if (result.error > result.error_affine + (result.interior.used ? kInteriorAllowance : 0)) {
        result.vertices = aligned.vertices;
        result.error = aligned.error;
        result.flagged = true;
        result.reasons.push_back("the local fit did not reduce the error; kept the affine alignment");
      }
      result.timings.local_ms = milliseconds_since(local_start);
    }
  }
  return finish(std::move(result), start);
}

FitResult fit_atlas(const atlas::Atlas& atlas, const FitImage& image, const FitOptions& options) {
  return Fitter(atlas, options).fit(image);
}

FitImage scaled_fit_image(const FitImage& image, double factor) {
  GENEATLAS_ASSERT(factor > 0 && factor <= 1, "scaled_fit_image shrinks an image");
  FitImage out;
  out.pixel_size_um = image.pixel_size_um / factor;
  const cv::Size size(std::max(1, cvRound(image.tissue_mask.cols * factor)), std::max(1, cvRound(image.tissue_mask.rows * factor)));
  cv::Mat area;
  cv::resize(image.tissue_mask != 0, area, size, 0, 0, cv::INTER_AREA);
  out.tissue_mask = area >= 128;
  // About one point per output pixel along the outline: the input has about 1 / factor.
  const Eigen::Index step = std::max<Eigen::Index>(1, static_cast<Eigen::Index>(std::floor(1 / factor)));
  const Eigen::Index count = (image.boundary_points.rows() + step - 1) / step;
  out.boundary_points.resize(count, 2);
  out.boundary_normals.resize(count, 2);
  for (Eigen::Index i = 0; i < count; ++i) {
    out.boundary_points.row(i) = image.boundary_points.row(i * step) * factor;
    out.boundary_normals.row(i) = image.boundary_normals.row(i * step);
  }
  return out;
}

namespace {

// Whether an alignment scales the atlas far from the image's pixel size or stretches it
// (the rules that flag a fit, FitOptions::flag_scale_ratio and flag_anisotropy).
// `slack` (>= 1) widens both rules.
bool implausible_scale(const Eigen::Matrix2d& linear, double pixel_size_um, const FitOptions& options, double slack = 1) {
  const Eigen::Vector2d scales = Eigen::JacobiSVD<Eigen::Matrix2d>(linear).singularValues() * pixel_size_um;
  return scales(0) > options.flag_scale_ratio * slack || scales(1) < 1 / (options.flag_scale_ratio * slack) ||
         scales(0) > options.flag_anisotropy * slack * scales(1);
}
bool implausible_scale(const FitResult& aligned, double pixel_size_um, const FitOptions& options) {
  return implausible_scale(aligned.affine.linear, pixel_size_um, options);
}

// The tissue's moments, or nothing for a mask too degenerate to have them.
std::optional<Moments> mask_moments_if_any(const cv::Mat& mask) {
  try {
    return mask_moments(mask);
  } catch (const Error&) {
    return std::nullopt;
  }
}

// Whether the PCA map alone (every candidate's scales are its) breaks the scale rules by
// `slack` more than they allow.
bool far_implausible_pca(const Fitter& fitter, const Moments& tissue, double pixel_size_um, double slack) {
  try {
    return implausible_scale(pca_candidates(fitter.atlas_moments(), tissue)[0].linear, pixel_size_um, fitter.options(),
                             slack);
  } catch (const Error&) {
    return false;  // a degenerate outline: let the alignment say so
  }
}

}  // namespace

SectionChoice fit_best_section(const std::vector<Fitter>& fitters, const FitImage& image, const SectionChoiceOptions& options) {
  if (fitters.empty()) throw Error("fit: no atlas section to choose from");
  SectionChoice choice;
  const std::size_t n = fitters.size();
  choice.affine_errors.assign(n, 1.0);
  choice.aligned_in_full.assign(n, false);
  choice.errors.assign(n, std::nullopt);
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  const std::size_t aligned = std::min<std::size_t>(n, static_cast<std::size_t>(std::max(1, options.aligned_sections)));
  if (aligned < n) {
    // Screening: every section aligned quickly on a small copy of the image.
    const Clock::time_point start = Clock::now();
    const double factor = std::min(1.0, static_cast<double>(options.screen_width_px) / image.tissue_mask.cols);
    const FitImage small = factor < 1 ? scaled_fit_image(image, factor) : image;
    std::vector<bool> implausible(n, false), pruned(n, false);
    if (const std::optional<Moments> tissue = mask_moments_if_any(small.tissue_mask))
      for (std::size_t i = 0; i < n; ++i)
        pruned[i] = far_implausible_pca(fitters[i], *tissue, small.pixel_size_um, options.screen_scale_slack);
    if (std::all_of(pruned.begin(), pruned.end(), [](bool p) { return p; })) pruned.assign(n, false);
    for (std::size_t i = 0; i < n; ++i) {
      if (pruned[i]) {
        implausible[i] = true;  // its affine error stays 1: not screened
        continue;
      }
      const FitResult aligned =
          fitters[i].align(small, options.screen_affine_iterations, options.screen_refined_candidates);
      choice.affine_errors[i] = aligned.error_affine;
      implausible[i] = implausible_scale(aligned, small.pixel_size_um, fitters[i].options());
    }
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return std::pair(implausible[a], choice.affine_errors[a]) < std::pair(implausible[b], choice.affine_errors[b]);
    });
    choice.screening_ms = milliseconds_since(start);
  }
  // The best-ranked aligned at full resolution; the least affine error wins and is fitted.
  std::size_t best = order[0];
  std::vector<bool> implausible(n, true);
  for (std::size_t rank = 0; rank < aligned; ++rank) {
    const std::size_t i = order[rank];
    const FitResult alignment = fitters[i].align(image);
    choice.affine_errors[i] = alignment.error_affine;
    choice.aligned_in_full[i] = true;
    implausible[i] = implausible_scale(alignment, image.pixel_size_um, fitters[i].options());
    if (std::pair(implausible[i], choice.affine_errors[i]) < std::pair(implausible[best], choice.affine_errors[best])) best = i;
  }
  for (std::size_t rank = 0; rank < aligned; ++rank)
    if (order[rank] != best) choice.margin = std::min(choice.margin, choice.affine_errors[order[rank]] - choice.affine_errors[best]);
  choice.best_index = best;
  choice.best = fitters[best].fit(image);
  choice.errors[best] = choice.best.error;
  return choice;
}

}  // namespace geneatlas::fit
