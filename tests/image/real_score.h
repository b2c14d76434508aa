#pragma once
// Scores of an image analysis against Allen's own expression masks of real ISH crops
// (../shared/data/allen_ish/crops, issue 15 "Measured"): block r, precision, and the
// expressing cells per mm² of genes Allen finds unexpressed.
#include <filesystem>
#include <string>
#include <vector>

#include "geneatlas/image/analysis.h"

namespace geneatlas::image::test {

struct AllenCrop {
  std::string gene, cell_type;
  std::filesystem::path image, mask;
  double pixel_size_um = 0;
};

// The crops listed in DIR/manifest.csv; empty when DIR is absent. Throws geneatlas::Error
// on a malformed manifest.
std::vector<AllenCrop> read_allen_crops(const std::filesystem::path& directory);

struct CropScore {
  double mask_fraction = 0;   // share of the crop's pixels Allen calls expressing
  cv::Point mask_offset;      // the shift that registers Allen's mask to its image
  int cells = 0, estimated = 0;
  double tissue_mm2 = 0;
  double block_r = 0;         // Pearson r over 50 µm tissue blocks: our cells vs Allen's fraction
  double precision = 0;       // share of our cells within 9 µm of an Allen expressing pixel
  double cells_per_mm2 = 0;   // our expressing cells per mm² of tissue
  bool expressed() const { return mask_fraction >= 0.003; }
};

// Allen's masks of these crops sit a few pixels off their images (5 px in x in every crop
// of the shared set). The offset is found per crop as the integer shift within ±8 px that
// puts the mask on the darkest fine detail of the image (mean of the OD minus its 8 px
// blur under the mask): this registers the two without looking at any detection.
cv::Point register_mask(const cv::Mat& image, const cv::Mat& mask);

// `mask`: Allen's 8-bit mask (expressing = above 64), registered or not by the caller.
CropScore score_crop(const ImageAnalysis& analysis, const cv::Mat& mask, cv::Point offset);

}  // namespace geneatlas::image::test
