#include "geneatlas/phantom/deformation.h"

#include <cmath>

namespace geneatlas::phantom {
namespace {
constexpr double kPi = 3.141592653589793;
constexpr int kWarpModes = 4;
constexpr double kMaxGradient = 0.45;  // < 1/2: the warp stays a diffeomorphism
}  // namespace

Vec2 SmoothWarp::displacement(const Vec2& x) const {
  Vec2 d = Vec2::Zero();
  for (const WarpMode& m : modes) d += m.amplitude * std::sin(m.wave_vector.dot(x) + m.phase);
  return d;
}

double SmoothWarp::max_displacement() const {
  double sum = 0;
  for (const WarpMode& m : modes) sum += m.amplitude.norm();
  return sum;
}

double SmoothWarp::max_gradient() const {
  double sum = 0;
  for (const WarpMode& m : modes) sum += m.amplitude.norm() * m.wave_vector.norm();
  return sum;
}

SmoothWarp random_warp(Rng& rng, double brain_length_um, const DeformationOptions& options) {
  SmoothWarp warp;
  const double budget = options.max_warp_fraction * brain_length_um * rng.uniform(0.5, 1.0);
  std::vector<double> shares(kWarpModes);
  double share_sum = 0;
  for (double& s : shares) share_sum += (s = rng.uniform(0.2, 1.0));
  for (int i = 0; i < kWarpModes; ++i) {
    WarpMode mode;
    const double wavelength = brain_length_um * rng.uniform(0.6, 2.0);
    const double direction = rng.uniform(0, 2 * kPi);
    mode.wave_vector = (2 * kPi / wavelength) * Vec2(std::cos(direction), std::sin(direction));
    const double amplitude_direction = rng.uniform(0, 2 * kPi);
    mode.amplitude = budget * shares[i] / share_sum *
                     Vec2(std::cos(amplitude_direction), std::sin(amplitude_direction));
    mode.phase = rng.uniform(0, 2 * kPi);
    warp.modes.push_back(mode);
  }
  if (const double g = warp.max_gradient(); g > kMaxGradient)
    for (WarpMode& m : warp.modes) m.amplitude *= kMaxGradient / g;
  return warp;
}

AffineMap random_linear_part(Rng& rng, const Vec2& centre, const DeformationOptions& options) {
  AffineMap affine;
  affine.rotation_deg = rng.uniform(-options.max_rotation_deg, options.max_rotation_deg);
  const double scale = 1 + rng.uniform(-options.max_scale_change, options.max_scale_change);
  const double anisotropy = rng.uniform(-options.max_anisotropy, options.max_anisotropy);
  affine.scale = Vec2(scale * (1 + 0.5 * anisotropy), scale * (1 - 0.5 * anisotropy));
  const double a = affine.rotation_deg * kPi / 180;
  Eigen::Matrix2d rotation;
  rotation << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  affine.linear = rotation * affine.scale.asDiagonal();
  affine.offset = centre - affine.linear * centre;
  return affine;
}

Positions apply_warp(const SmoothWarp& warp, const Positions& points) {
  Positions out(points.rows(), 2);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Vec2 p = points.row(i).transpose();
    out.row(i) = (p + warp.displacement(p)).transpose();
  }
  return out;
}

Positions apply_affine(const AffineMap& affine, const Positions& points) {
  Positions out(points.rows(), 2);
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    out.row(i) = affine(points.row(i).transpose()).transpose();
  return out;
}

}  // namespace geneatlas::phantom
