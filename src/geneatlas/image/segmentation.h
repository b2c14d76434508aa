#pragma once
// Tissue versus background (the paper's sec. 3.1, figure 7 middle), with quality flags.
//
// On the flattened OD image (optical_density.h): smooth, threshold half way between the
// background level and the unstained tissue level (the 50% point of the blurred edge),
// remove thin lines (bubble rims, fibres), take the outer contours of the foreground, keep the largest piece and the pieces near
// it that are neither dust nor much darker than tissue (a detached olfactory bulb, not a
// stain), fill their holes. All sizes are
// physical (µm) and converted with the pixel size.
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace geneatlas::image {

struct SegmentationOptions {
  double smoothing_um = 3.3;          // Gaussian sigma applied before thresholding
  double level_block_um = 50;         // blocks whose floors are split into glass and tissue
  double floor_quantile = 0.2;        // a block's floor: this quantile of its pixels
  double max_line_width_um = 15;      // thinner foreground (a bubble's rim, a fibre) is removed
  double min_piece_area_mm2 = 0.01;   // smaller foreground pieces are dust
  double min_piece_fraction = 0.005;  // a kept extra piece has at least this share of the largest
  double max_piece_gap_um = 1000;     // ... lies at most this far from it (bounding boxes)
  double max_piece_darkness =
      1.5;                        // ... and its unstained level is at most this times the tissue's
  double min_contrast_od = 0.02;  // tissue must be this much darker than the background
  double min_tissue_area_mm2 = 0.5;  // less tissue than this: no tissue
  double similar_piece_ratio = 0.5;  // a second piece this large relative to the first: flagged
  double border_touch_um = 100;      // tissue along the image border longer than this: flagged
  double contamination_fraction =
      0.03;                   // dark area outside the tissue / tissue area: flagged above
  double min_solidity = 0.7;  // tissue area / convex hull area below this: flagged
  double noise_sigmas = 5;    // thresholds at least this many background noise sigmas
  // Tissue paler than the threshold (half way to the tissue level) is kept down to this
  // share of the tissue's contrast where it joins darker tissue (hysteresis): real
  // sections fade towards their cut edges, and white matter is pale.
  double edge_fraction = 0.1;
  // ... and above the darkest glass: this quantile, over the glass blocks, of each block's
  // 90% quantile (shading the illumination field left, the flanks of dust).
  double glass_ceiling_quantile = 0.99;
  // The outermost pixels of that are kept above the middle of their own edge, measured on
  // the tissue and glass within this distance.
  double edge_window_um = 15;
  // Glass is smooth: a block whose smoothed OD spread (90% - 10% quantile of its pixels) is below
  // this is glass-like; tissue, even pale, is textured by its cells and fibres. When the
  // paler class of blocks is textured, the frame shows (almost) no glass (a crop inside
  // the section) and tissue is every block but the glass-like ones.
  double glass_max_texture_od = 0.008;
  // ... but when at least this share of the blocks is glass-like and their median floor
  // lies min_contrast_od below the textured blocks', glass is visible and they are the
  // glass (expression covering much of a section makes a class of its own).
  double min_glass_share = 0.1;
  // The section's expected area (e.g. the atlas section's, scaled), 0 when unknown; an
  // area off by more than area_tolerance (a fraction) is flagged. A section with half
  // of it missing inside the field of view is otherwise a plausible convex shape.
  double expected_area_mm2 = 0;
  double area_tolerance = 0.25;
};

enum class QualityFlag {
  no_tissue,             // nothing tissue-like, or too little contrast
  touches_border,        // the section is cut by the image border
  several_large_pieces,  // two or more pieces of similar size (two sections, or a broken one)
  heavy_contamination,   // much dark material outside the tissue
  irregular_outline,     // the tissue is far from convex (contamination attached, torn section)
  unexpected_area,       // the area is far from SegmentationOptions::expected_area_mm2
};

const char* to_string(QualityFlag flag);

struct QualityIssue {
  QualityFlag flag;
  std::string reason;  // human-readable, with the measured value and the limit
};

struct Quality {
  std::vector<QualityIssue> issues;
  bool ok() const { return issues.empty(); }
  bool has(QualityFlag flag) const;
};

struct TissuePiece {
  double area_um2 = 0;  // inside its outer contour, holes included
  cv::Rect bounds;      // pixels
  bool kept = false;    // part of the tissue mask
};

struct Segmentation {
  cv::Mat mask;  // CV_8U, 255 inside the section's outline (holes filled), else 0
  cv::Mat
      tissue;  // CV_8U, 255 where the section has tissue: mask without holes (ventricles, tears)
  double area_um2 = 0;                           // of mask
  double tissue_area_um2 = 0;                    // of tissue
  std::vector<std::vector<cv::Point>> outlines;  // outer contours of the kept pieces (pixels)
  std::vector<TissuePiece> pieces;  // every foreground piece not counted as dust, largest first
  cv::Mat smoothed_od;              // CV_32F, the field the threshold was applied to
  double threshold_od = 0;          // OD above background: tissue for sure
  double edge_threshold_od = 0;     // ... tissue where it joins tissue above threshold_od
  double background_od = 0;         // median background level after flattening
  double background_noise_od = 0;   // robust sigma of the smoothed background
  double tissue_od = 0;             // unstained tissue level (lower quartile of the tissue class)
  bool glass_visible = true;        // false: a crop inside the section, tissue found by texture
  double contamination_um2 = 0;     // foreground outside the kept pieces
  double solidity = 1;
  Quality quality;
};

// `flat_od`: CV_32F OD above the background (flatten_background). Pixels, y down.
Segmentation segment_tissue(const cv::Mat& flat_od, double pixel_size_um,
                            const SegmentationOptions& options = {});

}  // namespace geneatlas::image
