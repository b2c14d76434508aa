#pragma once
// Rasterising a subdivided atlas into a label image, for Dice scores, region masks and
// phantom anatomy. Shared by the atlas builder, the phantom generator and the fitter so
// that all of them draw quads identically.
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::viz {

// Affine map from atlas coordinates (µm, y up) to pixel coordinates (y down):
// pixel = linear * atlas + offset.
struct PixelMap {
  Eigen::Matrix2d linear = Eigen::Matrix2d::Identity();
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();
  Vec2 operator()(const Vec2& p) const { return linear * p + offset; }
  // Uniform `pixel_size_um` pixels with the atlas point `origin` at pixel (0, 0) and y flipped.
  static PixelMap uniform(double pixel_size_um, const Vec2& origin);
};

// Fills every level-k quad with value_of_quad(q) (0 is left for "outside") in a CV_16U
// image of `size`. `pixel_positions` are the level-k vertex positions already in pixels.
// Quads drawn later win on shared edges. A value of 0 skips the quad.
cv::Mat rasterize_quads(const subdiv::Level& level, const Positions& pixel_positions,
                        const std::function<int(int quad)>& value_of_quad, cv::Size size);

// Label image whose value is 1 + index of the quad's region in `region_ids` (0 outside).
cv::Mat rasterize_regions(const subdiv::Level& level, const Positions& pixel_positions,
                          const std::vector<int>& region_ids, cv::Size size);

// Applies `map` to every row of atlas positions.
Positions to_pixels(const Positions& atlas_positions, const PixelMap& map);

// Dice coefficient 2|A∩B| / (|A|+|B|) of the pixels equal to `label` in two label images;
// 1 when the label is absent from both.
double dice(const cv::Mat& labels_a, const cv::Mat& labels_b, int label);

}  // namespace geneatlas::viz
