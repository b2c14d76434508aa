#include "real_score.h"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "geneatlas/core/error.h"
#include "geneatlas/image/optical_density.h"

namespace geneatlas::image::test {

std::vector<AllenCrop> read_allen_crops(const std::filesystem::path& directory) {
  std::vector<AllenCrop> crops;
  const auto manifest = directory / "manifest.csv";
  std::ifstream in(manifest);
  if (!in) return crops;
  std::string line;
  std::getline(in, line);  // file,mask,gene,cell_type,width,height,pixel_size_um_estimate,...
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::stringstream row(line);
    for (std::string field; std::getline(row, field, ',');) fields.push_back(field);
    if (fields.size() < 7) throw Error(fmt::format("{}: malformed row '{}'", manifest.string(), line));
    crops.push_back({fields[2], fields[3], directory / fields[0], directory / fields[1],
                     std::stod(fields[6])});
  }
  return crops;
}

namespace {

cv::Mat shifted(const cv::Mat& mask, cv::Point offset) {
  cv::Mat out;
  const cv::Mat move = (cv::Mat_<double>(2, 3) << 1, 0, offset.x, 0, 1, offset.y);
  cv::warpAffine(mask, out, move, mask.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  return out;
}

}  // namespace

cv::Point register_mask(const cv::Mat& image, const cv::Mat& mask) {
  const cv::Mat od = raw_optical_density(image);
  cv::Mat blurred, detail;
  cv::GaussianBlur(od, blurred, cv::Size(0, 0), 8);
  detail = od - blurred;
  const cv::Mat expressing = mask > 64;
  if (cv::countNonZero(expressing) == 0) return {0, 0};
  cv::Point best{0, 0};
  double best_mean = -1e9;
  for (int dy = -8; dy <= 8; ++dy)
    for (int dx = -8; dx <= 8; ++dx) {
      const double mean = cv::mean(detail, shifted(expressing, {dx, dy}))[0];
      if (mean > best_mean) {
        best_mean = mean;
        best = {dx, dy};
      }
    }
  return best;
}

CropScore score_crop(const ImageAnalysis& analysis, const cv::Mat& mask, cv::Point offset) {
  GENEATLAS_ASSERT(mask.size() == cv::Size(analysis.width, analysis.height),
                   "mask and image sizes differ");
  CropScore score;
  score.mask_offset = offset;
  const cv::Mat expressing = shifted(mask > 64, offset);
  score.mask_fraction = cv::countNonZero(expressing) / static_cast<double>(expressing.total());
  const auto& cells = analysis.cells.cells;
  score.cells = static_cast<int>(cells.size());
  for (const Cell& c : cells) score.estimated += c.estimated;
  const cv::Mat& tissue = analysis.segmentation.tissue;
  const double px = analysis.pixel_size_um;
  score.tissue_mm2 = cv::countNonZero(tissue) * px * px * 1e-6;
  score.cells_per_mm2 = score.tissue_mm2 > 0 ? score.cells / score.tissue_mm2 : 0;

  cv::Mat distance;
  cv::distanceTransform(expressing == 0, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  int near = 0;
  for (const Cell& c : cells) {
    const int x = std::clamp(static_cast<int>(std::lround(c.position.x())), 0, distance.cols - 1);
    const int y = std::clamp(static_cast<int>(std::lround(c.position.y())), 0, distance.rows - 1);
    near += distance.at<float>(y, x) * px <= 9.0;
  }
  score.precision = cells.empty() ? 0 : near / static_cast<double>(cells.size());

  const int block = std::max(1, static_cast<int>(std::lround(50 / px)));
  const int bw = analysis.width / block, bh = analysis.height / block;
  std::vector<double> counts(static_cast<std::size_t>(bw) * bh, 0);
  for (const Cell& c : cells) {
    const int bx = static_cast<int>(c.position.x()) / block, by = static_cast<int>(c.position.y()) / block;
    if (bx >= 0 && by >= 0 && bx < bw && by < bh) counts[static_cast<std::size_t>(by) * bw + bx] += 1;
  }
  std::vector<double> ours, allen;
  for (int by = 0; by < bh; ++by)
    for (int bx = 0; bx < bw; ++bx) {
      const cv::Rect r(bx * block, by * block, block, block);
      if (cv::countNonZero(tissue(r)) * 2 < r.area()) continue;
      ours.push_back(counts[static_cast<std::size_t>(by) * bw + bx]);
      allen.push_back(cv::countNonZero(expressing(r)) / static_cast<double>(r.area()));
    }
  const auto n = static_cast<double>(ours.size());
  double mo = 0, ma = 0;
  for (std::size_t i = 0; i < ours.size(); ++i) mo += ours[i] / n, ma += allen[i] / n;
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t i = 0; i < ours.size(); ++i) {
    sxy += (ours[i] - mo) * (allen[i] - ma);
    sxx += (ours[i] - mo) * (ours[i] - mo);
    syy += (allen[i] - ma) * (allen[i] - ma);
  }
  score.block_r = sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0;
  return score;
}

}  // namespace geneatlas::image::test
