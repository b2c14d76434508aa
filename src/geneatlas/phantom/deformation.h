#pragma once
// The anatomy of a phantom: the atlas's M0 moved by a smooth non-affine warp (variation
// between mice, tissue distortion) and then a global affine map (sectioning and slide
// placement), both in the atlas frame (µm, x posterior, y dorsal).
//
//   warped   = x + sum_i a_i sin(k_i . x + phase_i)     (the warp, applied to M0 vertices)
//   deformed = linear * warped + offset                 (the affine map)
//
// The warp is a diffeomorphism: the sum of |a_i| |k_i| is kept below 1/2, so the map's
// Jacobian I + grad d stays invertible everywhere.
#include <vector>

#include <Eigen/Core>

#include "geneatlas/core/geometry.h"
#include "geneatlas/phantom/random.h"

namespace geneatlas::phantom {

struct DeformationOptions {
  double max_rotation_deg = 30;
  double max_scale_change = 0.10;  // isotropic scale in [1 - s, 1 + s]
  double max_anisotropy = 0.03;    // x and y scales differ by up to this fraction
  double max_warp_fraction = 0.05; // warp amplitude bound as a fraction of the brain's length
};

struct WarpMode {
  Vec2 amplitude = Vec2::Zero();  // µm
  Vec2 wave_vector = Vec2::Zero();  // radians per µm
  double phase = 0;
};

struct SmoothWarp {
  std::vector<WarpMode> modes;
  Vec2 displacement(const Vec2& x) const;
  // Upper bound of |displacement| (sum of amplitudes) and of the Jacobian's deviation from I.
  double max_displacement() const;
  double max_gradient() const;
};

struct AffineMap {
  Eigen::Matrix2d linear = Eigen::Matrix2d::Identity();
  Vec2 offset = Vec2::Zero();
  double rotation_deg = 0;
  Vec2 scale = Vec2::Ones();
  Vec2 operator()(const Vec2& x) const { return linear * x + offset; }
};

// A random warp for a brain whose longest bounding-box side is `brain_length_um`.
SmoothWarp random_warp(Rng& rng, double brain_length_um, const DeformationOptions& options);

// Rotation and scales about `centre` (the offset keeps `centre` fixed; callers add the
// translation that places the brain in the image).
AffineMap random_linear_part(Rng& rng, const Vec2& centre, const DeformationOptions& options);

// Applies warp then affine to every row.
Positions apply_warp(const SmoothWarp& warp, const Positions& points);
Positions apply_affine(const AffineMap& affine, const Positions& points);

}  // namespace geneatlas::phantom
