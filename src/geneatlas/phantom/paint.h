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

// A deposit of precipitate, in pixel coordinates (y down); overlapping stamps add.
struct Stamp {
  enum class Shape : std::uint8_t {
    kCell,  // a stained soma: an anti-aliased disc of `radius`, OD `peak` at its centre, 20% less at the rim
    kBump,  // a smooth bump peak * (1 - d²/radius²)² (contamination)
  };
  Vec2 centre = Vec2::Zero();
  double radius = 1;  // px
  double peak = 0;    // OD
  Shape shape = Shape::kCell;
};

// Contamination stains: irregular blobs of precipitate anywhere on a slide of `canvas`
// pixels, appended to `stamps`. `heavy` is the bad image mode. Scales with the pixel size.
void add_contamination(std::vector<Stamp>& stamps, Rng& rng, bool heavy, double pixel_size_um, cv::Size canvas);

struct ComposeOptions {
  std::uint64_t texture_seed = 0;
  double stain_strength = 1;   // multiplies the tissue OD (the stamps are already scaled)
  bool uneven_illumination = false;
  std::uint64_t illumination_seed = 0;
};

// The BGR image from the label image (CV_16U: 1 + region index, 0 outside; it sets the
// tissue tone), the tissue mask (CV_8U, 255 where tissue is drawn, else 0) and the
// precipitate `stamps` (added in their order).
cv::Mat compose(const cv::Mat& labels, const cv::Mat& tissue_mask, const TissueLook& look,
                const std::vector<Stamp>& stamps, const ComposeOptions& options);

// Dust specks and fibres, drawn over everything.
void add_dust(cv::Mat& image, Rng& rng, double pixel_size_um);
// Air bubbles: a dark refracting rim and a faintly brighter inside.
void add_bubbles(cv::Mat& image, Rng& rng, double pixel_size_um);

}  // namespace geneatlas::phantom
