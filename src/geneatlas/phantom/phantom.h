#pragma once
// Synthetic sagittal ISH section images with ground truth (docs/phantoms.md).
//
// A phantom is the atlas section deformed (phantom/deformation.h), drawn as tissue at
// image resolution, filled with cells at a physical density, each cell given an
// expression level by a gene (phantom/expression.h), and photographed with optional
// artefacts. Everything is decided by two seeds: `seed` (the mouse, the slide, the
// artefacts) and `gene_seed` (the gene's programmes), so one gene imaged in many mice
// keeps its anatomical pattern.
//
// Frames: atlas µm (x posterior, y dorsal) and image pixels (x right, y down; pixel (i, j)
// covers [i, i+1) x [j, j+1), so its centre is (i + 0.5, j + 0.5)); truth.pixel_map maps
// the first to the second.
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/phantom/deformation.h"
#include "geneatlas/phantom/expression.h"
#include "geneatlas/phantom/structures.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::phantom {

// Artefacts of slide preparation and imaging; each one seeded by the phantom's seed.
struct Artefacts {
  bool illumination = true;  // uneven illumination (vignetting and a gradient)
  bool dust = true;          // dark specks and fibres on the slide
  bool stains = false;       // contamination: stain blobs on the slide (paper sec. 3.1)
  bool bubbles = false;      // air bubbles under the cover slip
  bool tear = false;         // a crack from the edge into the tissue
  bool missing_piece = false;  // a piece cut off at an edge
  // A deliberately bad image that the pipeline must flag: heavy contamination and about
  // half the brain missing (implies stains and a large missing piece).
  bool bad = false;

  static Artefacts none();
  static Artefacts all();  // every artefact except `bad`
  // Each artefact present with a fixed probability, drawn from `seed`.
  static Artefacts random(std::uint64_t seed);
  // "none", "all", "random" or a comma list of illumination,dust,stains,bubbles,tear,missing;
  // throws geneatlas::Error naming an unknown item. `seed` is used by "random".
  static Artefacts parse(const std::string& list, std::uint64_t seed);
  std::string to_string() const;  // the comma list
};

struct PhantomOptions {
  std::uint64_t seed = 1;       // mouse, slide and artefacts
  std::uint64_t gene_seed = 1;  // the gene
  double pixel_size_um = 3.3;
  // The canvas is at least this large and grows to keep `margin_um` of background all
  // around the (deformed) brain.
  int min_width_px = 3500, min_height_px = 2000;
  double margin_um = 300;
  double cell_density_per_mm2 = 4000;
  DeformationOptions deformation;
  Artefacts artefacts;
  // How visible the anatomy is in the unstained tissue (docs/phantoms.md, "Anatomy in the
  // tint"): 0 = only the regions' faint tones, 1 = the contrasts measured on a real section.
  // Unset: with the CCF's structures drawn per slide, uniform in [0, 1.2] (faint on about a
  // sixth of the slides); without them 0.
  std::optional<double> anatomy_contrast;
};

// A cell of the truth: every cell of the imaged tissue, expressing or not.
struct Cell {
  Vec2 pixel = Vec2::Zero();  // image pixels, y down
  ExpressionLevel level = ExpressionLevel::kNone;
  int quad = -1;              // level-`count_level` quad containing it
};

struct PhantomTruth {
  int section = 0;
  std::string atlas_name;
  std::vector<int> region_ids;               // label l of the label image is region_ids[l - 1]
  std::vector<std::string> region_acronyms;  // same order
  std::uint64_t seed = 0, gene_seed = 0;
  double pixel_size_um = 3.3;
  viz::PixelMap pixel_map;  // atlas µm (deformed frame) -> pixels
  AffineMap affine;         // deformed = affine(warped)
  SmoothWarp warp;
  Positions m0_warped_um;    // M0 after the warp only
  Positions m0_deformed_um;  // affine(warp(M0)): the true M0 of this image, atlas frame
  Gene gene;
  Artefacts artefacts;
  // Slide-wide tissue tint: the unstained tissue's mean OD over 0.039, the median of the
  // real images (measured 0.014-0.087). The cells' ODs do not follow it: their levels are
  // absolute ODs above the tissue (docs/phantoms.md).
  double stain_strength = 1;
  double anatomy_contrast = 0;  // PhantomOptions::anatomy_contrast as drawn
  bool anatomy_structures = false;  // the tint follows the CCF's structures (a StructureSlice was given)
  std::vector<Cell> cells;
  int count_level = 5;
  int raster_level = 3;  // mesh level the label image (and so the mask) is drawn from
  // counts[q] = {high, medium, low, none} cells in level-`count_level` quad q (the
  // paper's four-tuple, sec. 4.1).
  std::vector<std::array<int, 4>> quad_counts;
  double tissue_area_um2 = 0;  // area of the mask
};

struct Phantom {
  cv::Mat image;   // CV_8UC3, BGR
  // CV_16U: 1 + region index, 0 outside; viz::rasterize_regions of the deformed atlas at
  // truth.raster_level (3: within a fraction of a pixel of the level-k mesh).
  cv::Mat labels;
  cv::Mat mask;    // CV_8U: 255 on tissue (labels of non-hole regions, minus torn or missing parts)
  PhantomTruth truth;
};

// CPU time of each stage of PhantomGenerator::generate (for benchmarks).
struct StageTimes {
  double anatomy_s = 0;  // deformation, subdivision to the counting level, canvas
  double labels_s = 0;   // label image, torn or missing parts, tissue mask
  double cells_s = 0;    // cell sites, their quads, anatomy and expression levels
  double drawing_s = 0;  // the picture: texture, stain, light and artefacts
  double total() const { return anatomy_s + labels_s + cells_s + drawing_s; }
};

// Precomputes what depends only on the atlas (subdivision hierarchy, region roles,
// cortical depth), then makes phantoms of it. Thread-compatible: generate is const.
class PhantomGenerator {
 public:
  // `count_level`: the mesh level for the label image and the per-quad counts (paper: 5).
  // `structures`: the CCF structures of the section's plane (StructureSource::slice_for),
  // for the tint's anatomy below the regions; without them only the regions' tones and
  // the drawn fascicles show.
  explicit PhantomGenerator(atlas::Atlas atlas, int count_level = 5, std::optional<StructureSlice> structures = std::nullopt);

  // `times`, when given, receives the CPU time of each stage.
  Phantom generate(const PhantomOptions& options, StageTimes* times = nullptr) const;

  const atlas::Atlas& atlas() const { return atlas_; }
  const subdiv::Hierarchy& hierarchy() const { return hierarchy_; }
  const AnatomyFacts& facts() const { return facts_; }
  int count_level() const { return count_level_; }

 private:
  double cortical_depth(const Vec2& atlas_um) const;
  // The dense layer at an undeformed atlas position of region index `region`.
  DenseLayer layer_at(const Vec2& atlas_um, int region) const;
  // Whether the quad with these undeformed corners may hold part of `layer`.
  bool quad_may_hold(const std::array<Vec2, 4>& rest_corners, int region, DenseLayer layer) const;
  // The tint's tone multiplier on TissueLook's anatomy lattice (see generate).
  cv::Mat anatomy_tone(const PhantomTruth& truth, const cv::Mat& labels, std::uint64_t seed) const;

  atlas::Atlas atlas_;
  int count_level_;
  subdiv::Hierarchy hierarchy_;
  Positions rest_positions_;  // undeformed level-k positions
  std::vector<std::uint8_t> rest_quad_positive_;  // level-k quad is counter-clockwise at rest
  std::vector<int> quad_region_;                  // region index of each level-k quad
  AnatomyFacts facts_;
  std::vector<int> region_ids_;
  std::vector<double> region_density_;  // cell density factor per region index
  std::vector<double> region_tone_;     // tissue stain factor per region index
  std::vector<double> region_grain_;    // fine texture strength per region index
  std::vector<double> region_anatomy_tone_;  // measured tone of the region's grey matter (docs/phantoms.md)
  int striatum_region_ = -1;
  std::optional<StructureSlice> structures_;
  int hippocampus_region_ = -1, cerebellum_region_ = -1;
  // The dentate granule band: a C-shaped elliptic arc in HPF (atlas frame).
  Vec2 dentate_centre_ = Vec2::Zero(), dentate_axes_ = Vec2::Ones();
  // Distance to the outer surface of the undeformed brain, on a coarse grid.
  cv::Mat depth_um_;
  Vec2 depth_origin_ = Vec2::Zero();
  double depth_cell_um_ = 10;
};

// The part `rect` (pixels) of a phantom, as a phantom of its own: image, labels and mask
// cropped, the pixel map moved, the cells inside kept (shifted) and the per-quad counts
// and tissue area recounted. A crop of a region is what a microscope's field shows: mostly
// tissue, often no glass. Throws geneatlas::Error when `rect` is empty or not inside.
Phantom crop_phantom(const Phantom& phantom, cv::Rect rect);
// The rectangle of `size` centred on the pixels of the region named `acronym` (moved to
// lie inside the image); throws geneatlas::Error naming an unknown region or one not drawn.
cv::Rect region_crop_rect(const Phantom& phantom, const std::string& acronym, cv::Size size);

// Truth as JSON (keys in docs/phantoms.md); `image_file` is recorded when given.
nlohmann::json truth_to_json(const Phantom& phantom, const std::string& image_file = "");

// Writes the image (format by extension: .png, .jpg, .tif), the truth JSON and, when
// `mask_file` is given, the mask PNG. Throws geneatlas::Error when a file cannot be written.
void write_phantom(const Phantom& phantom, const std::filesystem::path& image_file,
                   const std::filesystem::path& truth_file,
                   const std::optional<std::filesystem::path>& mask_file = std::nullopt);

struct LibraryOptions {
  int genes = 10;
  std::uint64_t first_gene_seed = 1;
  std::uint64_t first_seed = 1;  // image i uses seed first_seed + i (a different mouse each)
  std::optional<std::string> artefacts;  // a list for Artefacts::parse; default: random per image
  std::string image_extension = ".png";
};

// Writes N phantoms of one section into `directory` (gene_NNNN.png, gene_NNNN.truth.json)
// and manifest.csv with columns file,gene,section,truth,gene_seed,seed. Returns the
// manifest path.
std::filesystem::path write_library(const PhantomGenerator& generator, PhantomOptions base,
                                    const LibraryOptions& library, const std::filesystem::path& directory);

}  // namespace geneatlas::phantom
