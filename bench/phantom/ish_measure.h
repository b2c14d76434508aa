#pragma once
// Measurements of brightfield ISH images that calibrate the phantoms (docs/phantoms.md,
// "Calibrated on real images"): the same code measures the real Allen crops and phantoms
// drawn at the same pixel size, so the two can be compared figure by figure.
//
// Units: OD is decadic, -log10(I / white) per channel, white = the glass level of the
// image (its brightest pixels where it shows too little glass); "OD" alone is the mean
// over R, G, B. Channel triples are in OpenCV order (B, G, R). Sizes are µm.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace geneatlas::bench {

// Quantiles of a sample (q in [0, 1]); NaN for an empty sample.
double quantile_of(std::vector<double> values, double q);

struct ImageFigures {
  std::string name;
  double pixel_um = 0;
  double glass_fraction = 0;   // share of 50 µm blocks that are clean glass
  cv::Vec3d white{0, 0, 0};    // glass level per channel (grey levels)
  double tissue_od = 0;        // median local reference (unstained tissue OD) over tissue
  cv::Vec3d tissue_colour{0, 0, 0};  // per-channel OD of unstained tissue (median reference)
  double mask_fraction = 0;    // share of the frame the expressing mask covers
  // Expressing pixels (mask, excess >= 0.1): median per-channel OD excess over the local
  // reference, and that direction scaled to mean 1.
  cv::Vec3d stain_excess{0, 0, 0}, stain_direction{0, 0, 0};
  // The same at the peaks of the strongest 10% of expressing cells.
  cv::Vec3d strong_direction{0, 0, 0};
  std::vector<double> peaks;             // expressing cells' peak OD excess (maxima inside the mask)
  std::vector<double> background_peaks;  // maxima away from the mask (non-expressing tissue)
  std::vector<double> diameters_um;      // isolated expressing cells: diameter of the half-peak area
  std::vector<double> spacing_um;        // expressing peaks >= 0.25: distance to the nearest other
  // 50 µm blocks of tissue away from the mask: block mean OD minus its reference.
  std::vector<double> block_excess;
  cv::Vec3d tint_direction{0, 0, 0};     // per-channel excess of the top 5% of those blocks (mean 1)
  // Tissue blocks' median OD over the image's median tissue block (fibre tracts pale, dense layers dark).
  std::vector<double> tone_ratio;
  // The mask's dense part (pixels with >= 60% of a 30 µm disc expressing): its area, its
  // thickness (2 x area / perimeter) and its median excess.
  double dense_area_mm2 = 0, dense_thickness_um = 0, dense_excess = 0;
  // Dense part's integrated excess over an isolated cell's (median of >= 10), per mm².
  double dense_cells_per_mm2 = 0;
  double isolated_cell_integral = 0;  // OD x µm² of one isolated cell
  // Mean OD of non-expressing tissue by distance from the tissue's edge (glass or hole),
  // minus that at 160-320 µm; bins in kEdgeBinsUm. Empty without glass.
  std::vector<double> edge_profile;
};

inline constexpr double kEdgeBinsUm[] = {0, 5, 10, 20, 40, 80, 160, 320};

// `image` BGR 8-bit; `mask` CV_8U (> 64 = expressing) or empty; `exclude` a rectangle to
// ignore (a painted label box), may be empty.
ImageFigures measure_image(const std::string& name, const cv::Mat& image, const cv::Mat& mask, double pixel_um,
                           cv::Rect exclude = {});

// The x shift (pixels, |dx| <= 10) that best aligns `mask` with the image's OD (the
// correlation of mask > 64 with the mean OD); the mask is then read at x + dx.
int best_mask_shift(const cv::Mat& image, const cv::Mat& mask);
cv::Mat shift_x(const cv::Mat& mask, int dx);

}  // namespace geneatlas::bench
