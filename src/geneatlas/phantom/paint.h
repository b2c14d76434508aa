#pragma once
// Drawing a phantom: a Beer-Lambert model of brightfield light through two absorbers, the
// tissue's own faint violet-grey and the dark purple-blue ISH precipitate, followed by
// the optical artefacts. Optical densities (OD) are natural-log units per colour channel.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/phantom/random.h"

namespace geneatlas::phantom {

// How each label of the label image is drawn (index = label value; 0 = outside).
struct TissueLook {
  std::vector<float> tone;   // tissue OD factor, 0 for background or holes
  std::vector<float> grain;  // strength of the fine stain texture
};

// Adds one stained cell: an anti-aliased disc of `radius_px` centred at `centre` (pixel
// coordinates, y down), with precipitate OD `peak` at its centre.
void stamp_cell(cv::Mat& stain_od, const Vec2& centre, double radius_px, double peak);

// Contamination stains: irregular blobs of precipitate on the slide. `heavy` is the bad
// image mode. Scales with the pixel size.
void add_contamination(cv::Mat& stain_od, Rng& rng, bool heavy, double pixel_size_um);

struct ComposeOptions {
  std::uint64_t texture_seed = 0;
  double stain_strength = 1;   // multiplies the tissue OD (the cells are already scaled)
  bool uneven_illumination = false;
  std::uint64_t illumination_seed = 0;
};

// The BGR image from the label image (CV_16U), the precipitate OD (CV_32F) and the
// removed-tissue mask (CV_8U, non-zero = no tissue).
cv::Mat compose(const cv::Mat& labels, const TissueLook& look, const cv::Mat& stain_od,
                const cv::Mat& removed, const ComposeOptions& options);

// Dust specks and fibres, drawn over everything.
void add_dust(cv::Mat& image, Rng& rng, double pixel_size_um);
// Air bubbles: a dark refracting rim and a faintly brighter inside.
void add_bubbles(cv::Mat& image, Rng& rng, double pixel_size_um);

}  // namespace geneatlas::phantom
