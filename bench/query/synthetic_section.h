#pragma once
// Synthetic expression data for the query benchmark on the default atlas's section 6 at
// level 5 (399 level-0 quads, 408,576 level-5 quads; thalamus 24,576 and isocortex 55,296
// of them): genes drawn from a mixture of expression patterns (absent, ubiquitous,
// region-specific, graded, sparse, spots, cortical layers) with Poisson cell counts at
// ~4,000 cells/mm^2 (region densities 0.8..1.6 times that), i.e. ~0.6 cells per level-5
// quad, so that most level-5 codes are 0.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/query/source.h"

namespace geneatlas::query::bench {

inline constexpr int kSection = 6;
inline constexpr double kCellsPerMm2 = 4000;

struct SyntheticSection {
  atlas::Atlas atlas;  // level 0, the default section
  // Per level-5 quad: centre in mm (x posterior, y dorsal); for isocortex quads the depth
  // below the brain's surface as a fraction of the cortex's thickness, else -1; the
  // cumulative probabilities of 0..7 cells in 32-bit fixed point.
  std::vector<float> x, y, cortex_depth;
  std::vector<std::array<std::uint32_t, 8>> cells_cdf;
  std::vector<int> region_index;  // per level-0 quad, index into atlas.regions
  float x_min = 0, x_max = 0, y_min = 0, y_max = 0;
};
SyntheticSection synthetic_section();

enum class Pattern { absent, ubiquitous, regional, graded, sparse, spot, layer };
// Writes gene g's level-5 counts (deterministic in g) into `finest` (resized) and returns
// its pattern.
Pattern synthetic_gene(const SyntheticSection& section, int gene, std::vector<QuadCounts>& finest);

// Name of gene g: "g" + 5 digits, so ids ascend with names.
std::string synthetic_gene_name(int gene);

}  // namespace geneatlas::query::bench
