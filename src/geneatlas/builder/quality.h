#pragma once
// How well an atlas matches the label image it was built from: per-region Dice of the
// rasterised level-k atlas, and the distance from its limit crease curves (level k) to
// the traced pixel-edge boundaries.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/builder/boundary.h"

namespace geneatlas::builder {

struct RegionQuality {
  int region_id = 0;
  std::string acronym;
  double dice = 0;
  double area_fraction = 0;  // of the section's brain area
};

struct CurveQuality {
  std::string between;  // "A|B" region acronyms, "outside" for the brain's outline
  double mean_um = 0, max_um = 0;
};

struct Quality {
  std::vector<RegionQuality> regions;
  std::vector<CurveQuality> curves;
  double mean_dice = 0, min_dice = 0;
  double min_dice_large = 1;  // over regions larger than 1% of the section
  std::string worst_region;
  double mean_curve_um = 0;   // over all curve sample points
  std::string worst_curve;    // the boundary with the largest mean distance
  double worst_curve_mean_um = 0;
  int quads = 0;
  int inverted_quads = 0;     // level-0 quads crossing themselves or with an inverted descendant up to level 6
  int level = 5;
};

// `labels`: region label image (value = region id, 0 outside) with pixel (c, r) covering
// atlas [c, c+1) x [rows-r-1, rows-r) times pixel_um, as trace_boundaries assumes.
Quality measure_quality(const atlas::Atlas& atlas, const cv::Mat& labels, double pixel_um, int level = 5);

nlohmann::json to_json(const Quality& quality);

}  // namespace geneatlas::builder
