#pragma once
// The query engine (paper sec. 4.2-4.3): which genes of a section have a given expression
// pattern in a region. Norms, summaries and the exactness proof: docs/query.md.
//
//   query::Query q;
//   q.section = 6;
//   q.regions = {"thalamus"};
//   q.target = query::UniformTarget{query::Level::high};
//   query::QueryResult r = query::run_query(store, q);  // r.matches best first
#include <array>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "geneatlas/query/source.h"

namespace geneatlas::query {

// Quads at one level 0..5; a level-j quad stands for its level-5 descendants.
struct QuadSet {
  int level = 0;
  std::vector<std::int64_t> quads;
};

// The same level everywhere in the query region.
struct UniformTarget {
  Level level = Level::high;
};

// Levels painted on parts of the region; later strokes paint over earlier ones, and region
// quads that no stroke covers have the `background` level. Strokes may reach outside the
// region; only the part inside counts.
struct PaintStroke {
  QuadSet quads;
  Level level = Level::high;
};
struct PaintedTarget {
  std::vector<PaintStroke> strokes;
  Level background = Level::none;
};

// Another gene's pattern in the same section; that gene is left out of the answer.
struct GeneTarget {
  std::string gene;
};

using Target = std::variant<UniformTarget, PaintedTarget, GeneTarget>;

enum class Norm { l1, chi2 };

struct Query {
  int section = 0;
  // The region: the union of the named atlas regions (name, acronym or any ontology
  // structure a region covers, case-insensitive) and/or the union of the painted quad
  // sets. When both are given the region is their intersection (painting a part of an
  // anatomical region).
  std::vector<std::string> regions;
  std::vector<QuadSet> painted;
  Target target = UniformTarget{};
  Norm norm = Norm::l1;
  int top_k = 10;
  // Full scan of every gene at level 5 instead of the multi-resolution search; both give
  // the same answer.
  bool exhaustive = false;
  // The level whose quads are compared (0..5). Below 5 each level-j quad Q meeting the region
  // counts with the gene's cells summed over its part in the region, so a quad holds many
  // cells instead of ~0.6; answered by a full scan (docs/query.md, "Comparing at a coarser
  // level").
  int level = kFinestLevel;
};

// L1: sum over the region's level-5 quads (level-`level` quads) of |av_gene - av_target| in
// levels (eq. 3, av in steps of 1/85 level). chi2: sum over those quads of the chi-squared
// distance of counts.
struct Match {
  std::string gene;
  double error = 0;
};

struct QueryStats {
  std::int64_t region_quads = 0;  // level-5 quads in the region
  // genes_at_level[j]: genes whose error (bound) was computed from level-j data.
  std::array<std::int64_t, kFinestLevel + 1> genes_at_level{};
  std::int64_t finest_bytes_read = 0;   // level-5 data read (target gene included)
  std::int64_t summary_bytes_read = 0;  // levels 0..4
};

struct QueryResult {
  std::vector<Match> matches;  // ascending error, ties by gene name; at most top_k
  QueryStats stats;
};

// Throws geneatlas::Error for an unknown section, region or gene, an empty region (empty
// painted set, or painting outside the named regions), quads or levels out of range,
// top_k <= 0.
QueryResult run_query(const ExpressionStore& store, const Query& query);
QueryResult run_query(const ExpressionSource& section, const Query& query);

}  // namespace geneatlas::query
