#pragma once
// Expressing cells: detection, expression level, and the estimate of non-expressing
// ("none") cells per area (the paper's sec. 4.1). Built for real ISH/IHC sections of any
// chromogen (docs/image_analysis.md, "Cells"), with one set of parameters for every image.
//
// A stained cell is a small dark peak of the flattened OD image (sought on a difference of
// Gaussians, so that a faint cell pressed against a dark one keeps its peak). Its signal is
// the peak OD (Gaussian-smoothed at the cell scale) minus the local reference for unstained
// tissue: a low quantile of the tissue's OD in a window a few cell layers wide, so that the
// non-specific tint of a cell-dense layer raises its own reference while a truly stained
// band, darker than its surroundings by more than any tint, stands out. The stain's colour
// is learnt from the image's strongest cells; a candidate of another colour (dust, debris)
// is not a cell. Where stained cells touch (a granule layer), the count comes from the
// area's integrated signal divided by one isolated cell's, with estimated positions.
#include <Eigen/Core>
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
  float signal_od = 0;     // OD above the unstained tissue
  bool estimated = false;  // placed inside a dense area from its integrated signal
};

struct CellOptions {
  double cell_diameter_um = 10;  // a neuron's soma; sets the smoothing and the peak window
  // Signal (mean OD over the colour channels above the local reference) of each level.
  // low_od lies above the tint of non-expressing cell-dense layers (under 0.2 on the Allen
  // sections, docs/image_analysis.md); high_od below the peaks of the strongest expression
  // (Prox1's dentate granule cells: median 0.52), so that it is high in every section.
  double low_od = 0.25;
  double medium_od = 0.33;
  double high_od = 0.42;
  double surround_weight = 6;              // peaks on smoothed + w (smoothed - surround)
  double surround_sigma_diameters = 0.35;  // the surround's Gaussian sigma, in cell diameters
  // Reference for unstained tissue: this quantile of the tissue's smoothed OD in a window
  // of reference_window_um, on a grid of reference_step_um (bilinear between nodes).
  double reference_window_um = 150;
  double reference_step_um = 50;
  double reference_quantile = 0.3;
  // Colour test (colour images): the OD a candidate adds to the unstained tissue must point
  // within this many degrees of the stain's colour learnt from the image's strongest cells,
  // or within 2.5 times their own median deviation from it where the stain varies more.
  double stain_angle_deg = 8;
  int min_cells_for_colour = 20;  // fewer strong candidates: no colour can be learnt, no test
  double max_stain_od = 1.5;      // darker is opaque (ink, debris): no chromogen gets there
  double edge_band_um = 10;       // within this of non-tissue, a cell needs twice low_od
  // Dense areas: a connected area above low_od of at least dense_min_cells cell areas.
  double dense_min_cells = 10;
  // Cells per mm² of section, expressing or not. Default from the description of the
  // images in issue 4 (about 4,000 cells/mm² in a 20 µm section); see docs/image_analysis.md.
  double density_per_mm2 = 4000;
};

struct CellDetection {
  std::vector<Cell> cells;
  double reference_od = 0;  // image-wide unstained tissue level (median of the reference grid)
  // Unit vector (B, G, R) of the stain's OD learnt from the image; zero when none was learnt
  // (grey image, or too few strong cells).
  Eigen::Vector3d stain = Eigen::Vector3d::Zero();
  double stain_angle_limit_deg = 0;  // the colour test's limit on this image
  int rejected_by_colour = 0;
  double cell_integrated_od = 0;  // one isolated cell's integrated signal (OD x px)
  int estimated_cells = 0;        // of cells, placed inside dense areas
  cv::Mat dense_areas;            // CV_8U, 255 in the dense areas counted by their signal
};

// Detects cells inside `tissue` (CV_8U, non-zero = tissue, holes excluded) on the flattened
// OD image. `image`: the decoded image the OD came from, for the colour test (empty or
// grey: none).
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
