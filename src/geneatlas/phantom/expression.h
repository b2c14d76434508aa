#pragma once
// Expression programmes of a phantom gene, in anatomical terms (the undeformed atlas frame),
// so that one gene looks the same in every mouse (seed) it is imaged in.
//
// A gene is a mix of one to three programmes (or `absent` alone). Each programme gives a
// cell a propensity in [0, 1]; the mix combines them as 1 - prod(1 - p_i). A cell's level
// follows from its propensity times a log-normal cell-to-cell factor (expression_level).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/core/geometry.h"

namespace geneatlas::phantom {

// The paper's four levels with its values (sec. 4.2): none 0, low 1, medium 2, high 3.
enum class ExpressionLevel : std::uint8_t { kNone = 0, kLow = 1, kMedium = 2, kHigh = 3 };
const char* level_name(ExpressionLevel level);

// The cell-dense layers a phantom draws (docs/phantoms.md, "Dense layers"): in HPF the
// dentate granule band, in CB the Purkinje layer and the granular layer under it.
enum class DenseLayer : std::int8_t { kNone = -1, kDentateGranule = 0, kPurkinje = 1, kCerebellarGranule = 2 };
inline constexpr int kDenseLayers = 3;
const char* layer_name(DenseLayer layer);

enum class ProgrammeKind {
  kRegion,      // on in one to three regions
  kGradient,    // rising along a direction, in one region or the whole brain
  kLaminar,     // a band at a depth below the cortical surface, in the cortex region
  kSparse,      // scattered single cells, in one region or the whole brain
  kHotspot,     // a Gaussian spot inside one region
  kUbiquitous,  // everywhere, with mild differences between regions
  kLayer,       // every cell of one dense layer (a cell-type marker: Prox1, Pcp2, ...)
  kAbsent,      // nowhere
};
const char* programme_name(ProgrammeKind kind);

struct Programme {
  ProgrammeKind kind = ProgrammeKind::kAbsent;
  double amplitude = 0;              // peak propensity
  std::vector<int> region_indices;   // restricts the programme; empty = whole brain
  Vec2 direction = Vec2::UnitX();    // gradient: unit direction of increase
  double ramp_start = 0, ramp_end = 1;  // gradient: projections (µm) where it goes 0 -> amplitude
  double depth_min_um = 0, depth_max_um = 0;  // laminar band
  Vec2 centre = Vec2::Zero();        // hotspot centre (µm)
  double radius_um = 0;              // hotspot: Gaussian sigma
  double fraction = 0;               // sparse: fraction of cells switched on
  std::vector<double> region_factors;  // ubiquitous: per region multiplier
  DenseLayer layer = DenseLayer::kNone;  // layer: which one
};

// What the programmes need to know about the atlas (precomputed once per atlas).
struct AnatomyFacts {
  int num_regions = 0;
  std::vector<std::string> region_acronyms;
  std::vector<std::uint8_t> region_is_hole;  // ventricles: no tissue, no cells
  int cortex_region = -1;                    // the layered region, -1 if none
  Vec2 bbox_min = Vec2::Zero(), bbox_max = Vec2::Zero();
  // Per region: bounding box and a few sample points (level-0 quad centres) inside it.
  std::vector<Vec2> region_min, region_max;
  std::vector<std::vector<Vec2>> region_samples;
  std::array<bool, kDenseLayers> layer_present{};  // the dense layers this atlas has
};

struct Gene {
  std::uint64_t seed = 0;
  std::vector<Programme> programmes;
  double responsive_fraction = 1;  // share of the cells that can express at all
};

// Draws the programmes of gene `gene_seed` (the seed alone decides).
Gene make_gene(std::uint64_t gene_seed, const AnatomyFacts& facts);

// A cell in anatomical terms.
struct AnatomicalPoint {
  Vec2 atlas_um = Vec2::Zero();  // undeformed atlas position
  int region_index = -1;
  double cortical_depth_um = 0;  // distance to the outer surface (used inside the cortex)
  DenseLayer layer = DenseLayer::kNone;
};

// Whether a layer programme of `gene` is on in `layer`: a marker gene is expressed by every
// cell of its layer, so those cells skip the gene's responsive fraction.
bool marks_layer(const Gene& gene, DenseLayer layer);

// Propensity in [0, 1]; `cell_key` is the cell's own random word (sparse programmes pick
// cells by it).
double propensity(const Gene& gene, const AnatomicalPoint& point, std::uint64_t cell_key);

// Level from propensity, with the cell's standard normal draw `cell_normal` (log-normal
// spread of expression between cells) and `responsive_uniform` in [0, 1).
ExpressionLevel expression_level(const Gene& gene, double propensity, double cell_normal,
                                 double responsive_uniform);

// `region_acronyms[i]` names region index i in the output.
nlohmann::json to_json(const Gene& gene, const std::vector<std::string>& region_acronyms);

}  // namespace geneatlas::phantom
