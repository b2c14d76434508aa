#pragma once
// Synthetic fitting cases with a known answer: an egg-shaped, bent atlas with four
// regions (asymmetric, so that PCA's sign and mirror choices have one right answer),
// and images made from it by a known affine map and a smooth non-affine warp applied at
// a finer level than the fit uses (so the truth is not exactly representable).
#include <opencv2/core.hpp>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/fit/image_data.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::test {

// nx x ny quads (nx divisible by 3, ny even) over an egg about 2 * half_width µm wide
// and 2 * half_height µm high, centred near the origin. Regions 0 (anterior third),
// 1 (posterior bottom), 2 and 3 (posterior top, split at 2/3 of the width). `bend` lowers
// both ends by that fraction of the half height (not an affine change of shape).
atlas::Atlas egg_atlas(int nx, int ny, double half_width_um = 5000, double half_height_um = 2800, double bend = 0.3);

struct SyntheticCase {
  fit::FitImage image;
  cv::Mat true_labels;  // CV_16U, 1 + region index
};

// Atlas -> pixels by `affine`, then the warp p += amplitude * (sin(pi v) cos(pi u / 2),
// 0.8 sin(pi u)) with (u, v) the position relative to the centre of the aligned shape,
// in half-extents. Drawn at `truth_level`. Boundary points are the outline vertices at
// that level, with outward normals, optionally jittered along the normal by noise_px;
// edge points are the vertices of the internal crease curves at that level.
SyntheticCase make_case(const atlas::Atlas& atlas, const viz::PixelMap& affine, double amplitude_px,
                        cv::Size size, int truth_level = 5, double noise_px = 0, unsigned seed = 1);

// Boundary points the way an image analysis would find them, independent of the mesh:
// every pixel of the mask's outer contours (cv::findContours), positions averaged over
// +-3 contour pixels and moved half a pixel outward onto the pixel edge, normals from the
// chord over +-6 contour pixels, pointing out of the tissue.
void contour_boundary(const cv::Mat& mask, Positions& points, Positions& normals);

// Rotation by `degrees` (counter-clockwise as seen on screen), uniform scale 1 / um_per_px,
// y flipped into pixels, optionally mirrored left-right, taking the atlas point
// `atlas_centre` (µm) to the pixel `centre`.
viz::PixelMap pose(double degrees, double um_per_px, bool mirrored, const Vec2& centre,
                   const Vec2& atlas_centre = Vec2::Zero());

// The centre of an atlas's bounding box (µm).
Vec2 bounding_box_centre(const atlas::Atlas& atlas);

// Mean over regions present in either image of the per-region Dice score.
double mean_dice(const cv::Mat& labels_a, const cv::Mat& labels_b, int num_regions);

}  // namespace geneatlas::test
