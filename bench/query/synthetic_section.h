#pragma once
// A synthetic sagittal section for the query benchmark: a 20 x 20 level-0 atlas of a
// 10 mm x 6 mm section (400 level-0 quads, 409,600 level-5 quads of ~146 um^2) with
// realistic region sizes (thalamus 13 level-0 quads = 13,312 level-5 quads, isocortex 60 =
// 61,440), and genes drawn from a mixture of expression patterns (absent, ubiquitous,
// region-specific, graded, sparse, spots, cortical layers) with Poisson cell counts at
// ~4000 cells/mm^2, i.e. ~0.6 cells per level-5 quad.
#include <cstdint>
#include <string>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/query/source.h"

namespace geneatlas::query::bench {

inline constexpr int kColumns = 20, kRows = 20;
inline constexpr double kWidthMm = 10, kHeightMm = 6, kCellsPerMm2 = 4000;

atlas::Atlas synthetic_atlas();

// Centre of every level-5 quad in mm, x posterior, y dorsal.
struct QuadCentres {
  std::vector<float> x, y;
};
QuadCentres quad_centres();

// Gene g of the library (deterministic in g): its name and level-5 counts.
enum class Pattern { absent, ubiquitous, regional, graded, sparse, spot, layer };
// Writes gene g's level-5 counts into `finest` (resized) and returns its pattern.
Pattern synthetic_gene(const atlas::Atlas& atlas, const QuadCentres& centres, int gene,
                       std::vector<QuadCounts>& finest);

// Name of gene g: "g" + 5 digits, so ids ascend with names.
std::string synthetic_gene_name(int gene);

}  // namespace geneatlas::query::bench
