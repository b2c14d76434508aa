// Full scan and exact multi-resolution search (paper sec. 4.3). docs/query.md has the
// definitions and the proof that every coarse bound is a lower bound of the level-5 error.
#include <algorithm>
#include <optional>
#include <tuple>

#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/query/norms.h"
#include "geneatlas/query/query.h"
#include "geneatlas/query/region.h"

namespace geneatlas::query {
namespace {

std::string section_label(const ExpressionSource& source) {
  const atlas::Atlas& a = source.atlas();
  return a.section > 0 ? fmt::format("section {}", a.section) : fmt::format("atlas \"{}\"", a.name);
}

// The region at level 5 and the target on it, in the order of the region's runs.
struct FinestPlan {
  Runs runs;
  std::vector<std::uint8_t> target_codes;
  std::vector<Counts4> target_counts;  // gene target, chi-squared only
  std::optional<std::uint8_t> uniform_code;
  int target_gene = -1;
};

// The region at one coarse level: the level-j quads Q that meet it, with what the bounds
// need about the target on R cap Q.
struct CoarsePlan {
  int level = 0;
  Runs runs;
  std::vector<std::int32_t> in;                                  // level-5 quads of R cap Q
  std::vector<std::array<std::int32_t, kBands>> target_bands;  // L1: band sums over R cap Q
  std::vector<std::int8_t> target_level;  // chi2: the target's level on all of Q, or -1
  std::vector<Counts4> target_counts;    // chi2 gene target: counts over R cap Q
  bool exact = true;                     // L1: the bound equals the level-5 error

  std::int32_t full() const { return 1 << (2 * (kFinestLevel - level)); }
  // Starts the entry of coarse quad q (quads come in ascending order).
  void open(std::int64_t q, bool with_counts) {
    if (!runs.empty() && runs.back().first + runs.back().count == q) ++runs.back().count;
    else runs.push_back({q, 1});
    in.push_back(0);
    target_bands.push_back({});
    target_level.push_back(-2);  // no quad yet
    if (with_counts) target_counts.push_back({});
  }
  void add_level(std::int8_t level) {
    std::int8_t& t = target_level.back();
    t = t == -2 || t == level ? level : -1;
  }
  // Called when every entry is complete.
  void finish() {
    for (std::size_t e = 0; e < in.size(); ++e) {
      const bool inside = in[e] == full();
      if (!inside) target_level[e] = -1;
      for (std::int32_t d : target_bands[e])
        exact = exact && inside && (d == 0 || d == kCodesPerLevel * in[e]);
    }
  }
};

CoarsePlan plan_from_finest(const FinestPlan& finest, int level) {
  CoarsePlan plan;
  plan.level = level;
  const int shift = 2 * (kFinestLevel - level);
  const bool gene_counts = !finest.target_counts.empty();
  std::array<std::array<std::int32_t, kBands>, 256> bands{};
  for (int code = 0; code < 256; ++code)
    for (int i = 0; i < kBands; ++i)
      bands[code][i] = static_cast<std::int32_t>(code_bands(static_cast<std::uint8_t>(code))[i]);
  std::size_t at = 0;
  for (const QuadRange& r : finest.runs) {
    for (std::int64_t q = r.first; q < r.first + r.count; ++q, ++at) {
      if (plan.runs.empty() || (q >> shift) != plan.runs.back().first + plan.runs.back().count - 1)
        plan.open(q >> shift, gene_counts);
      ++plan.in.back();
      if (!finest.target_codes.empty()) {
        const std::uint8_t code = finest.target_codes[at];
        for (int i = 0; i < kBands; ++i) plan.target_bands.back()[i] += bands[code][i];
        plan.add_level(finest.target_gene >= 0 ? std::int8_t{-1} : static_cast<std::int8_t>(code / kCodesPerLevel));
      } else {
        plan.add_level(-1);
      }
      if (gene_counts)
        for (int c = 0; c < 4; ++c) plan.target_counts.back()[c] += finest.target_counts[at][c];
    }
  }
  plan.finish();
  return plan;
}

// The plan at a coarser level, by adding up the entries of a finer one.
CoarsePlan coarsen(const CoarsePlan& finer, int level) {
  CoarsePlan plan;
  plan.level = level;
  const int shift = 2 * (finer.level - level);
  const bool gene_counts = !finer.target_counts.empty();
  std::size_t e = 0;
  for (const QuadRange& r : finer.runs) {
    for (std::int64_t q = r.first; q < r.first + r.count; ++q, ++e) {
      if (plan.runs.empty() || (q >> shift) != plan.runs.back().first + plan.runs.back().count - 1)
        plan.open(q >> shift, gene_counts);
      plan.in.back() += finer.in[e];
      for (int i = 0; i < kBands; ++i) plan.target_bands.back()[i] += finer.target_bands[e][i];
      plan.add_level(finer.target_level[e]);
      if (gene_counts)
        for (int c = 0; c < 4; ++c) plan.target_counts.back()[c] += finer.target_counts[e][c];
    }
  }
  plan.finish();
  return plan;
}

// Offset of level-5 quad q in the region's arrays; q lies in the region.
std::int64_t region_position(const Runs& runs, const std::vector<std::int64_t>& offsets,
                             std::int64_t q) {
  const auto it = std::upper_bound(runs.begin(), runs.end(), q,
                                   [](std::int64_t v, const QuadRange& r) { return v < r.first; });
  const auto k = static_cast<std::size_t>(it - runs.begin()) - 1;
  return offsets[k] + (q - runs[k].first);
}

FinestPlan plan_finest(const ExpressionSource& source, const Query& query, QueryStats& stats) {
  FinestPlan plan;
  plan.runs = resolve_region(source.atlas(), query.regions, query.painted);
  const std::int64_t n = run_quads(plan.runs);
  const int n0 = source.num_level0_quads();
  if (const auto* uniform = std::get_if<UniformTarget>(&query.target)) {
    plan.uniform_code = level_code(uniform->level);
    plan.target_codes.assign(n, *plan.uniform_code);
  } else if (const auto* painted = std::get_if<PaintedTarget>(&query.target)) {
    plan.target_codes.assign(n, level_code(painted->background));
    std::vector<std::int64_t> offsets;
    for (std::int64_t at = 0; const QuadRange& r : plan.runs) offsets.push_back(std::exchange(at, at + r.count));
    bool touches = false;
    for (std::size_t i = 0; i < painted->strokes.size(); ++i) {
      const PaintStroke& stroke = painted->strokes[i];
      const std::string what = fmt::format("target stroke {} (level {})", i + 1, stroke.quads.level);
      if (stroke.quads.quads.empty()) throw Error(fmt::format("{}: no quads are painted", what));
      for (const QuadRange& r : intersect_runs(plan.runs, finest_runs(stroke.quads, n0, what))) {
        const std::int64_t at = region_position(plan.runs, offsets, r.first);
        std::fill_n(plan.target_codes.begin() + at, r.count, level_code(stroke.level));
        touches = true;
      }
    }
    if (!touches) throw Error("painted target: no stroke touches the query region");
  } else {
    const std::string& name = std::get<GeneTarget>(query.target).gene;
    plan.target_gene = source.find_gene(name);
    if (plan.target_gene < 0)
      throw Error(fmt::format("{} has no gene named \"{}\"", section_label(source), name));
    for (const QuadRange& r : plan.runs) {
      if (query.norm == Norm::l1) {
        const auto codes = source.finest_codes(plan.target_gene, r);
        plan.target_codes.insert(plan.target_codes.end(), codes.begin(), codes.end());
        stats.finest_bytes_read += r.count;
      } else {
        for (const QuadCounts& c : source.finest_counts(plan.target_gene, r))
          plan.target_counts.push_back(as_counts(c));
        stats.finest_bytes_read += r.count * std::int64_t{sizeof(QuadCounts)};
      }
    }
  }
  return plan;
}

class Search {
 public:
  Search(const ExpressionSource& source, const Query& query, QueryStats& stats)
      : source_(source), query_(query), stats_(stats), finest_(plan_finest(source, query, stats)) {
    stats_.region_quads = run_quads(finest_.runs);
  }

  QueryResult exhaustive() {
    std::vector<std::pair<double, int>> errors;
    for (int gene = 0; gene < source_.num_genes(); ++gene)
      if (gene != finest_.target_gene) errors.emplace_back(finest_error(gene), gene);
    const auto k = std::min<std::size_t>(query_.top_k, errors.size());
    std::partial_sort(errors.begin(), errors.begin() + k, errors.end());
    errors.resize(k);
    return result(errors);
  }

  QueryResult multiresolution() {
    // Plans from the finest summary level up, then cut after the first exact level.
    const std::span<const int> levels = source_.summary_levels();
    std::vector<CoarsePlan> coarse(levels.size());
    for (std::size_t i = levels.size(); i-- > 0;)
      coarse[i] = i + 1 == levels.size() ? plan_from_finest(finest_, levels[i]) : coarsen(coarse[i + 1], levels[i]);
    if (query_.norm == Norm::l1)
      for (std::size_t i = 0; i < coarse.size(); ++i)
        if (coarse[i].exact) {
          coarse.resize(i + 1);
          break;
        }
    // Stage s < coarse.size() bounds from coarse[s]; stage coarse.size() is level 5. The
    // last stage is final: level 5, or a coarse level where the L1 bound is exact.
    const int last = coarse.back().exact && query_.norm == Norm::l1
                         ? static_cast<int>(coarse.size()) - 1
                         : static_cast<int>(coarse.size());
    struct Node {
      double bound;
      bool final;
      int gene;
      int stage;
    };
    // Min-heap on (bound, gene). When a final node (e, g) is at the top, every other node
    // has bound > e, or bound = e and a larger id: its final error is >= e and ranks after
    // g. So the answer comes out by error, then gene id, i.e. name.
    const auto later = [](const Node& a, const Node& b) {
      return std::tie(a.bound, a.gene) > std::tie(b.bound, b.gene);
    };
    std::vector<Node> heap;
    heap.reserve(source_.num_genes());
    const std::vector<double> first = all_genes_bounds(coarse[0]);
    for (int gene = 0; gene < source_.num_genes(); ++gene)
      if (gene != finest_.target_gene)
        heap.push_back({first.empty() ? coarse_bound(gene, coarse[0]) : first[gene], last == 0, gene, 0});
    std::make_heap(heap.begin(), heap.end(), later);
    std::vector<std::pair<double, int>> found;
    while (static_cast<int>(found.size()) < query_.top_k && !heap.empty()) {
      std::pop_heap(heap.begin(), heap.end(), later);
      Node node = heap.back();
      heap.pop_back();
      if (node.final) {
        found.emplace_back(node.bound, node.gene);
        continue;
      }
      ++node.stage;
      const double bound = node.stage < static_cast<int>(coarse.size())
                               ? coarse_bound(node.gene, coarse[node.stage])
                               : finest_error(node.gene);
      node.bound = std::max(node.bound, bound);
      node.final = node.stage == last;
      heap.push_back(node);
      std::push_heap(heap.begin(), heap.end(), later);
    }
    return result(found);
  }

 private:
  QueryResult result(const std::vector<std::pair<double, int>>& found) const {
    QueryResult r;
    for (const auto& [error, gene] : found)
      r.matches.push_back({source_.gene_name(gene),
                           query_.norm == Norm::l1 ? error / kCodesPerLevel : error});
    r.stats = stats_;
    return r;
  }

  // The level-5 error: L1 in codes (an integer), or chi-squared.
  double finest_error(int gene) {
    ++stats_.genes_at_level[kFinestLevel];
    std::size_t at = 0;
    if (query_.norm == Norm::l1) {
      std::uint64_t sum = 0;
      for (const QuadRange& r : finest_.runs) {
        const auto codes = source_.finest_codes(gene, r);
        sum += finest_.uniform_code
                   ? sum_abs_diff(codes.data(), *finest_.uniform_code, codes.size())
                   : sum_abs_diff(codes.data(), finest_.target_codes.data() + at, codes.size());
        at += codes.size();
        stats_.finest_bytes_read += r.count;
      }
      return static_cast<double>(sum);
    }
    double sum = 0;
    for (const QuadRange& r : finest_.runs) {
      for (const QuadCounts& c : source_.finest_counts(gene, r)) {
        sum += finest_.target_gene >= 0
                   ? chi2_distance(as_counts(c), finest_.target_counts[at])
                   : chi2_to_level(as_counts(c), Level(finest_.target_codes[at] / kCodesPerLevel));
        ++at;
      }
      stats_.finest_bytes_read += r.count * std::int64_t{sizeof(QuadCounts)};
    }
    return sum;
  }

  // Every gene's bound at the plan's level from quad-major summaries, adding per gene in the
  // same quad order as coarse_bound; empty when the source does not hold them.
  std::vector<double> all_genes_bounds(const CoarsePlan& plan) {
    const auto genes = static_cast<std::size_t>(source_.num_genes());
    std::vector<double> bounds(genes, 0.0);
    std::size_t at = 0;
    const bool l1 = query_.norm == Norm::l1;
    for (const QuadRange& r : plan.runs)
      for (std::int64_t q = r.first; q < r.first + r.count; ++q, ++at) {
        if (l1) {
          const auto s = source_.band_sums_of_all_genes(plan.level, q);
          if (s.size() != genes) return {};
          const std::int64_t slack = std::int64_t{kCodesPerLevel} * (plan.full() - plan.in[at]);
          const auto& d = plan.target_bands[at];
          for (std::size_t g = 0; g < genes; ++g) {
            std::int64_t sum = 0;
            for (int i = 0; i < kBands; ++i) sum += band_lower_bound(s[g].band[i], d[i], slack);
            bounds[g] += static_cast<double>(sum);  // integers below 2^53: exact
          }
          stats_.summary_bytes_read += static_cast<std::int64_t>(s.size_bytes());
        } else {
          const auto s = source_.count_sums_of_all_genes(plan.level, q);
          if (s.size() != genes) return {};
          for (std::size_t g = 0; g < genes; ++g) bounds[g] += chi2_quad_bound(as_counts(s[g]), plan, at);
          stats_.summary_bytes_read += static_cast<std::int64_t>(s.size_bytes());
        }
      }
    if (!l1)
      for (double& b : bounds) b *= 1 - kChi2BoundDeflation;
    stats_.genes_at_level[plan.level] += static_cast<std::int64_t>(genes) - (finest_.target_gene >= 0);
    return bounds;
  }

  // The chi-squared bound of one coarse quad (docs/query.md).
  double chi2_quad_bound(const Counts4& x, const CoarsePlan& plan, std::size_t at) const {
    if (finest_.target_gene >= 0)
      return plan.in[at] == plan.full() ? chi2_distance(x, plan.target_counts[at])
                                        : chi2_distance_lower(x, plan.target_counts[at]);
    return plan.target_level[at] >= 0 ? chi2_to_level(x, Level(plan.target_level[at])) : 0.0;
  }

  double coarse_bound(int gene, const CoarsePlan& plan) {
    ++stats_.genes_at_level[plan.level];
    std::size_t at = 0;
    if (query_.norm == Norm::l1) {
      std::int64_t sum = 0;
      for (const QuadRange& r : plan.runs) {
        for (const BandSums& s : source_.band_sums(gene, plan.level, r)) {
          const std::int64_t slack = std::int64_t{kCodesPerLevel} * (plan.full() - plan.in[at]);
          for (int i = 0; i < kBands; ++i)
            sum += band_lower_bound(s.band[i], plan.target_bands[at][i], slack);
          ++at;
        }
        stats_.summary_bytes_read += r.count * std::int64_t{sizeof(BandSums)};
      }
      return static_cast<double>(sum);
    }
    double sum = 0;
    for (const QuadRange& r : plan.runs) {
      for (const CountSums& s : source_.count_sums(gene, plan.level, r)) sum += chi2_quad_bound(as_counts(s), plan, at++);
      stats_.summary_bytes_read += r.count * std::int64_t{sizeof(CountSums)};
    }
    return sum * (1 - kChi2BoundDeflation);
  }

  const ExpressionSource& source_;
  const Query& query_;
  QueryStats& stats_;
  FinestPlan finest_;
};

}  // namespace

QueryResult run_query(const ExpressionSource& section, const Query& query) {
  if (query.top_k <= 0) throw Error(fmt::format("query: top k must be at least 1, got {}", query.top_k));
  QueryStats stats;
  Search search(section, query, stats);
  return query.exhaustive ? search.exhaustive() : search.multiresolution();
}

QueryResult run_query(const ExpressionStore& store, const Query& query) {
  return run_query(store.section(query.section), query);
}

}  // namespace geneatlas::query
