#pragma once
// Drawing a phantom: a Beer-Lambert model of brightfield light through two absorbers, the
// tissue's own faint tint and the ISH precipitate (NBT/BCIP, blue-purple to brown-purple),
// followed by the optical artefacts. Optical densities (OD) are decadic, -log10 of the
// transmitted share, given as the mean over R, G, B; each absorber's colour spreads that
// mean over the channels (docs/phantoms.md, "Calibrated on real images").
#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/phantom/random.h"

namespace geneatlas::phantom {

// How each label of the label image is drawn (index = label value; 0 = outside).
struct TissueLook {
  std::vector<float> tone;   // tissue OD in units of ComposeOptions::tissue_od, 0 for background or holes
  std::vector<float> grain;  // strength of the fine stain texture
  // Optional tone multiplier by position (the anatomy below the regions): CV_32F nodes
  // every kAnatomyStep pixels, node (i, j) at pixel (i s, j s), bilinear between them; at
  // least (width / s + 2) x (height / s + 2). Empty: 1 everywhere.
  static constexpr int kAnatomyStep = 4;
  cv::Mat anatomy;
};

// A deposit of precipitate, in pixel coordinates (y down); overlapping stamps add.
struct Stamp {
  enum class Shape : std::uint8_t {
    kCell,  // a stained soma: an anti-aliased disc of `radius`, OD `peak` at its centre, 20% less at the rim
    kBump,  // a smooth bump peak * (1 - d²/radius²)² (contamination)
  };
  enum class Absorber : std::uint8_t {
    kStain,   // the precipitate, in ComposeOptions::stain_colour
    kTissue,  // the tissue's own tint (a non-expressing cell), in ComposeOptions::tissue_colour
  };
  Vec2 centre = Vec2::Zero();
  double radius = 1;  // px
  double peak = 0;    // mean OD
  Shape shape = Shape::kCell;
  Absorber absorber = Absorber::kStain;
};

using Colour = std::array<double, 3>;  // per-channel OD (B, G, R) per unit of mean OD: mean 1

// Contamination stains: irregular blobs of precipitate anywhere on a slide of `canvas`
// pixels, appended to `stamps`. `heavy` is the bad image mode. Scales with the pixel size.
void add_contamination(std::vector<Stamp>& stamps, Rng& rng, bool heavy, double pixel_size_um, cv::Size canvas);

// The colours measured on real Allen ISH images (bench/phantom/real_calibration).
inline constexpr Colour kMeanStainColour = {0.905, 1.110, 0.985};
// Per-slide hue: the stain colour moves along this axis (B up, R down: towards brown-purple).
inline constexpr Colour kStainHueAxis = {0.780, -0.181, -0.599};
inline constexpr Colour kTissueColour = {0.94, 1.16, 0.90};
// The stain colour at position `hue` along kStainHueAxis (measured range -0.144 .. 0.088).
Colour stain_colour(double hue);

// The share of a cell stamp's central OD that remains at its peak once the image is
// sampled at `pixel_um` and smoothed by a Gaussian of `smoothing_um` (mean over the cell's
// sub-pixel positions). A cell's level is the OD it shows at 2 µm resolution.
double peak_fraction(double radius_um, double pixel_um, double smoothing_um);

struct ComposeOptions {
  std::uint64_t texture_seed = 0;
  double tissue_od = 0.039;           // mean OD of tissue of tone 1
  Colour tissue_colour = kTissueColour;
  Colour stain_colour = kMeanStainColour;
  // Edge shading: the tissue OD fades towards non-tissue (glass, holes, tears) by
  // 1 - edge_fade * exp(-distance / edge_width_px).
  double edge_fade = 0, edge_width_px = 1;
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
