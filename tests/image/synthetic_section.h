#pragma once
// Synthetic brightfield ISH sections with known truth, drawn for the image tests and the
// benchmark (independent of the phantom generator): elliptical tissue with texture, a
// hole, detached pieces, stained cells of known level, uneven illumination, dust and
// contamination, sensor noise. Rendered physically: optical densities add, the light is
// 10^-OD times the illumination, then quantised.
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <vector>

#include "geneatlas/core/geometry.h"
#include "geneatlas/image/cells.h"

namespace geneatlas::image::test {

struct Ellipse {
  Vec2 centre{0, 0};
  double a = 1, b = 1;  // semi-axes, pixels
  double angle = 0;     // radians, rotation of the a axis from +x (toward +y, i.e. down)

  Vec2 to_local(const Vec2& p) const;
  // Signed distance to the outline, negative inside (exact, by Newton on the parameter).
  double signed_distance(const Vec2& p) const;
  // Unit outward normal at the outline point nearest p.
  Vec2 normal_near(const Vec2& p) const;
};

struct TrueCell {
  Vec2 position;  // pixels
  CellLevel level;
  double od;  // peak OD of the cell above the tissue, as seen at the cell's scale
};

struct SectionSpec {
  int width = 1000, height = 640;
  double pixel_size_um = 3.3;
  std::vector<Ellipse> pieces;  // tissue: union of these
  std::vector<Ellipse> holes;   // removed from the tissue (ventricles)
  std::vector<Ellipse>
      dark_regions;  // inside the tissue, darker by dark_region_od (internal edges)
  double dark_region_od = 0.0;
  double tissue_od = 0.08;                       // mean OD of unstained tissue
  double texture_od = 0.012;                     // amplitude of smooth texture
  // The tissue fades towards its outline as real sections do: its OD times
  // 1 - edge_fade exp(-depth / edge_fade_um) (depth inside the outline).
  double edge_fade = 0;
  double edge_fade_um = 50;
  cv::Vec3d tissue_absorption{0.85, 1.2, 0.95};  // relative OD per channel, B G R (mean 1)
  cv::Vec3d cell_absorption{0.55, 1.15, 1.3};
  double expressing_per_mm2 = 1500;
  std::vector<double> level_mix{1, 1, 1};  // relative share of low, medium, high
  double white = 0.96;                     // illumination at the centre, fraction of full scale
  double vignette = 0.25;                  // brightness loss at the corners
  double gradient = 0.12;                  // brightness change from left to right edge
  double noise = 2.0;                      // sensor noise sigma, 8-bit levels
  double blur_px = 0.7;                    // optics
  int dust_specks = 40;                    // small dark specks outside the tissue
  int contamination_blobs = 0;             // larger stains outside the tissue
  bool sixteen_bit = false;
  bool grey = false;
  unsigned seed = 1;
};

struct SyntheticSection {
  cv::Mat image;
  cv::Mat outline_mask;  // CV_8U 255 inside the union of pieces (holes filled)
  cv::Mat tissue_mask;   // outline minus holes
  std::vector<TrueCell> cells;
  SectionSpec spec;
};

// A brain-like default: a tilted ellipse with a ventricle and a detached bulb nearby.
SectionSpec typical_section(int width = 1000, int height = 640, unsigned seed = 1);

SyntheticSection draw_section(const SectionSpec& spec);

// Dice coefficient of two CV_8U masks (non-zero = inside).
double dice(const cv::Mat& a, const cv::Mat& b);

}  // namespace geneatlas::image::test
