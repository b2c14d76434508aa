#pragma once
// Expressing cells: detection, expression level, and the estimate of non-expressing
// ("none") cells per area (the paper's sec. 4.1).
//
// A stained cell is a small dark peak of the flattened OD image. Its signal is the peak
// OD (Gaussian-smoothed at the cell scale) minus the OD of the unstained tissue around
// it: the lower quantile of tissue OD in blocks of about 100 µm, clamped near the
// image-wide unstained level so that a dense patch of cells does not raise its own
// reference. Because both terms come from the same image after flattening, a brighter or
// dimmer slide, or a tissue tint that differs between slides, does not shift the levels.
// Thresholds are in OD units (mean over the colour channels) above that reference.
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "geneatlas/core/geometry.h"

namespace geneatlas::image {

// Values as in the paper's queries: high 3, medium 2, low 1, none 0.
enum class CellLevel { none = 0, low = 1, medium = 2, high = 3 };

const char* to_string(CellLevel level);

struct Cell {
  Vec2 position;  // pixels, y down (boundary.h's convention), sub-pixel
  CellLevel level = CellLevel::low;
  float signal_od = 0;  // OD above the unstained tissue
};

struct CellOptions {
  double cell_diameter_um = 11.5;  // typical stained cell body, ~3.5 px at 3.3 µm/px
  double low_od = 0.05;            // signal at least this: a detected (low) cell
  double medium_od = 0.21;
  double high_od = 0.35;
  double surround_weight = 6;              // peaks on smoothed + w (smoothed - surround)
  double surround_sigma_diameters = 0.35; // the surround's Gaussian sigma, in cell diameters
  // Colour test (colour images only): the OD a cell adds must be larger in red than in
  // blue by at least this fraction of its mean. The NBT/BCIP precipitate of ISH is
  // blue-purple (it absorbs red far more than blue); brown dust and grey debris on the
  // tissue are not. Set to a large negative value to switch the test off (another stain).
  double min_red_excess = 0.2;
  double reference_block_um = 100;           // blocks for the unstained tissue level
  double reference_quantile = 0.2;           // of the tissue OD in a block
  double reference_max_deviation_od = 0.03;  // local reference within this of the image-wide one
  // Cells per mm² of section, expressing or not. Default from the description of the
  // images in issue 4 (about 4,000 cells/mm² in a 20 µm section); see docs/image_analysis.md.
  double density_per_mm2 = 4000;
};

struct CellDetection {
  std::vector<Cell> cells;
  double reference_od = 0;  // image-wide unstained tissue level (flattened OD)
};

// Detects cells inside `tissue` (CV_8U, non-zero = tissue) on the flattened OD image.
// `image`: the decoded image the OD came from, for the colour test (empty or grey: none).
CellDetection detect_cells(const cv::Mat& flat_od, const cv::Mat& tissue, double pixel_size_um,
                           const CellOptions& options = {}, const cv::Mat& image = {});

// (density x tissue area) - expressing cells, floored at 0.
double estimate_none_cells(double tissue_area_um2, int expressing_cells, double density_per_mm2);

// Counts per level, indexed by CellLevel (none, low, medium, high).
using LevelCounts = std::array<long, 4>;

// Counts cells per level inside polygons, for the store's per-quad four-tuples. Holds a
// copy of the tissue mask and a bucket grid of the cells.
class CellCounter {
 public:
  CellCounter(const cv::Mat& tissue, const std::vector<Cell>& cells, double pixel_size_um,
              double density_per_mm2);

  // `polygon`: k x 2 vertex positions in pixels (either orientation, simple polygon).
  // A cell counts when its position is inside; tissue area is the number of tissue
  // pixels whose centre is inside. none = round(estimate_none_cells(...)).
  LevelCounts count(const Positions& polygon) const;
  // Tissue area inside the polygon, µm².
  double tissue_area_um2(const Positions& polygon) const;

 private:
  cv::Mat tissue_;
  std::vector<Cell> cells_;
  double pixel_size_um_, density_per_mm2_;
  int bucket_px_ = 32, buckets_x_ = 1, buckets_y_ = 1;
  std::vector<std::vector<int>> buckets_;
};

}  // namespace geneatlas::image
