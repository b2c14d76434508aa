#pragma once
// Brightfield images as optical density (OD) above the white background.
//
// A stain absorbs light, so OD = -log10(transmitted / incident) is additive over stains
// and independent of the lamp's brightness. Averaging OD over the colour channels makes
// any stain colour count (violet tissue, blue-purple cells, brown contamination). The
// incident light is not uniform (vignetting, gradients), so it is estimated from the
// background and divided out: a flattened image is 0 on clean glass everywhere.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace geneatlas::image {

// Mean over channels of -log10(sample / full scale), CV_32F, same size as `image`
// (CV_8U or CV_16U, 1 or 3 channels). A black sample counts as half a level.
cv::Mat raw_optical_density(const cv::Mat& image);

// OD of single channels of a BGR image (8 or 16 bit) at chosen pixels, for colour tests
// at a few points without a full-size buffer.
class ChannelOd {
 public:
  explicit ChannelOd(const cv::Mat& bgr);
  // OD of each channel (B, G, R), averaged over the (2r+1)^2 window around (x, y)
  // (clamped to the image).
  Eigen::Vector3d mean_od(int x, int y, int r = 0) const;

 private:
  const cv::Mat& bgr_;
  std::vector<float> lut_;
};

// The background's OD as a quadratic polynomial of the pixel position, in coordinates
// normalised by the image size (u = x / width, v = y / height; pixels, y down).
struct BackgroundField {
  Eigen::Matrix<double, 6, 1> coefficients =
      Eigen::Matrix<double, 6, 1>::Zero();  // 1 u v u^2 uv v^2
  int width = 1, height = 1;
  double at(double x, double y) const;
};

struct FlattenOptions {
  double block_um = 50;  // size of the blocks the background is estimated from
  // Glass is told from tissue by each block's floor, this quantile of its pixels: the
  // unstained tissue between stained cells, so that densely expressing tissue does not
  // form a third class above tissue that would pull the glass/tissue split up.
  double floor_quantile = 0.2;
};

struct FlatImage {
  cv::Mat od;  // CV_32F: OD above the local background, 0 on clean glass
  BackgroundField background;
  // Spread of the background OD across the image (field max - min over the image), a
  // measure of how uneven the illumination was.
  double illumination_range_od = 0;
};

// Estimates the background field from blocks that look like clean glass (starting from
// the image's outer ring, then iterating an Otsu split of the residual) and subtracts
// it. Takes the raw OD of raw_optical_density and flattens it in place (the result's od
// holds the same pixels), which spares a full-size buffer.
FlatImage flatten_background(cv::Mat&& raw_od, double pixel_size_um,
                             const FlattenOptions& options = {});

// The q-quantile of each block_px x block_px block of a CV_32F field (every second pixel
// of every second row), CV_32F of size (cols / block_px, rows / block_px); the last
// partial blocks are merged into their neighbours.
cv::Mat block_quantiles(const cv::Mat& field, int block_px, double q);
// The same for several quantiles in one pass over the field, one result per quantile.
std::vector<cv::Mat> block_quantiles(const cv::Mat& field, int block_px,
                                     const std::vector<double>& qs);

// Otsu's threshold of a sample of values (a 256-bin histogram between the sample's
// min and max). Returns the min for a constant sample.
double otsu_threshold(const std::vector<float>& values);

// q-quantile (0..1) of a sample, by partial sort; the sample is reordered.
double quantile(std::vector<float>& values, double q);

}  // namespace geneatlas::image
