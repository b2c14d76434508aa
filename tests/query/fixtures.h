#pragma once
// Small synthetic sections for the query tests: an atlas of n0 level-0 quads in a row and
// genes whose level-5 counts are built to stress the bounds (counts concentrated in one
// child, empty quads, large counts, blocks, exact copies for ties).
#include <random>
#include <string>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/query/memory_source.h"

namespace geneatlas::query::test {

// Level-0 quad q has region region_of[q]; regions are named "region <id>" with acronym
// "R<id>", and every region also covers the ontology structure "structure <id % 2>".
atlas::Atlas strip_atlas(const std::vector<int>& region_of);

// `count` genes named g000, g001, ... of mixed adversarial styles.
std::vector<GeneCounts> adversarial_genes(int num_level0_quads, int count, std::mt19937& rng);

// Reference level-5 errors computed straight from the definitions in docs/query.md, with
// none of the engine's code: per region quad target codes (L1) or per quad target counts.
double reference_l1(const std::vector<QuadCounts>& gene, const std::vector<std::int64_t>& quads,
                    const std::vector<int>& target_codes);
double reference_chi2(const std::vector<QuadCounts>& gene, const std::vector<std::int64_t>& quads,
                      const std::vector<std::array<double, 4>>& target);

}  // namespace geneatlas::query::test
