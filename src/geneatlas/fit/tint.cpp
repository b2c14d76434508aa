#include "geneatlas/fit/tint.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "geneatlas/core/error.h"

namespace geneatlas::fit {

float TintImage::at(double x, double y) const {
  constexpr float kNone = std::numeric_limits<float>::quiet_NaN();
  if (od.empty()) return kNone;
  const double u = x / step - 0.5, v = y / step - 0.5;
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= od.cols || v0 + 1 >= od.rows) return kNone;
  const float fu = static_cast<float>(u - u0), fv = static_cast<float>(v - v0);
  const float* r0 = od.ptr<float>(v0);
  const float* r1 = od.ptr<float>(v0 + 1);
  // A NaN corner makes the result NaN: no value is made up next to masked tissue.
  return (1 - fv) * ((1 - fu) * r0[u0] + fu * r0[u0 + 1]) + fv * ((1 - fu) * r1[u0] + fu * r1[u0 + 1]);
}

TintImage background_tint(const cv::Mat& flat_od, const cv::Mat& tissue, const std::vector<image::Cell>& cells,
                          const cv::Mat& dense_areas, double pixel_size_um, const TintOptions& options) {
  if (flat_od.empty() || flat_od.type() != CV_32F) throw Error("tint: the OD image must be a non-empty CV_32F image");
  if (tissue.size() != flat_od.size() || tissue.type() != CV_8U)
    throw Error("tint: the tissue mask must be CV_8U and of the OD image's size");
  if (!dense_areas.empty() && (dense_areas.size() != flat_od.size() || dense_areas.type() != CV_8U))
    throw Error("tint: the dense areas must be CV_8U and of the OD image's size");
  if (!(pixel_size_um > 0)) throw Error("tint: the pixel size must be positive");

  // Usable tissue: tissue minus the stained cells and the dense stained areas.
  cv::Mat usable = tissue != 0;
  if (!dense_areas.empty()) usable.setTo(0, dense_areas);
  const int radius = std::max(1, static_cast<int>(std::lround(options.cell_radius_um / pixel_size_um)));
  for (const image::Cell& c : cells)
    cv::circle(usable, cv::Point(static_cast<int>(std::lround(c.position.x())), static_cast<int>(std::lround(c.position.y()))),
               radius, cv::Scalar(0), cv::FILLED);
  cv::Mat weighted;
  flat_od.copyTo(weighted);
  weighted.setTo(0, usable == 0);

  TintImage out;
  out.step = std::max(1, static_cast<int>(std::lround(options.working_um / pixel_size_um)));
  const cv::Size small((flat_od.cols + out.step - 1) / out.step, (flat_od.rows + out.step - 1) / out.step);
  // Padded to whole working pixels so that working pixel u covers exactly [u s, (u + 1) s).
  const int pad_x = small.width * out.step - flat_od.cols, pad_y = small.height * out.step - flat_od.rows;
  cv::Mat support, sum;
  usable.convertTo(support, CV_32F, 1.0 / 255);
  cv::copyMakeBorder(support, support, 0, pad_y, 0, pad_x, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::copyMakeBorder(weighted, sum, 0, pad_y, 0, pad_x, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::resize(support, support, small, 0, 0, cv::INTER_AREA);
  cv::resize(sum, sum, small, 0, 0, cv::INTER_AREA);
  const double sigma = options.smoothing_um / (pixel_size_um * out.step);
  cv::GaussianBlur(support, support, cv::Size(), sigma);
  cv::GaussianBlur(sum, sum, cv::Size(), sigma);
  out.od = sum / support;
  out.od.setTo(std::numeric_limits<float>::quiet_NaN(), support < options.min_support);
  return out;
}

}  // namespace geneatlas::fit
