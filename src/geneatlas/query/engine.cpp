// Full scan and exact multi-resolution search (paper sec. 4.3). docs/query.md has the
// definitions and the proof that every coarse bound is a lower bound of the level-5 error.
#include <algorithm>
#include <cstdlib>
#include <limits>
#include <numeric>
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
  std::vector<bool> entry_exact;         // L1: this quad's bound equals its level-5 error
  bool exact = true;                     // L1: so for every quad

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
    entry_exact.assign(in.size(), true);
    for (std::size_t e = 0; e < in.size(); ++e) {
      const bool inside = in[e] == full();
      if (!inside) target_level[e] = -1;
      for (std::int32_t d : target_bands[e])
        entry_exact[e] = entry_exact[e] && inside && (d == 0 || d == kCodesPerLevel * in[e]);
      exact = exact && entry_exact[e];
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

// The region by level-0 quad for level-5 L1 errors from sparse codes (docs/query.md,
// "Level 5 from sparse codes"): the target's codes (0 outside R), R as a bitmap, and D(Q),
// the target's sum over R cap Q. Entries are those of the level-0 coarse plan (the level-0
// quads meeting R, ascending).
struct SparsePlan {
  std::vector<std::int64_t> quads;
  std::vector<std::int64_t> target_sum;
  std::vector<std::array<std::uint8_t, kFinestPerLevel0>> target;  // 0 outside R
  std::vector<std::array<std::uint64_t, kFinestPerLevel0 / 64>> in_region;
  std::vector<bool> inside;
  // Every entry, and the entries whose level-0 bound is not exact, in the source's storage
  // order: the engines read them as one forward stream per gene.
  std::vector<std::size_t> scan, refine;
  // Where the source holds them so: every gene's supports and level-0 band sums of the entry
  // at fixed strides (else null, and the engine asks the source gene by gene).
  std::vector<StridedSupports> supports;
  std::vector<const BandSums*> level0_sums;
};

SparsePlan plan_sparse(const ExpressionSource& source, const FinestPlan& finest, const CoarsePlan& level0) {
  SparsePlan plan;
  std::size_t at = 0;
  for (const QuadRange& r : finest.runs)
    for (std::int64_t q = r.first; q < r.first + r.count; ++q, ++at) {
      const std::int64_t q0 = q / kFinestPerLevel0;
      if (plan.quads.empty() || plan.quads.back() != q0) {
        plan.quads.push_back(q0);
        plan.target_sum.push_back(0);
        plan.target.push_back({});
        plan.in_region.push_back({});
      }
      const auto local = static_cast<std::size_t>(q % kFinestPerLevel0);
      plan.target.back()[local] = finest.target_codes[at];
      plan.target_sum.back() += finest.target_codes[at];
      plan.in_region.back()[local / 64] |= std::uint64_t{1} << (local % 64);
    }
  for (std::size_t e = 0; e < plan.quads.size(); ++e) {
    bool all = true;
    for (std::uint64_t w : plan.in_region[e]) all = all && w == ~std::uint64_t{0};
    plan.inside.push_back(all);
  }
  plan.scan.resize(plan.quads.size());
  std::iota(plan.scan.begin(), plan.scan.end(), std::size_t{0});
  std::sort(plan.scan.begin(), plan.scan.end(), [&](std::size_t a, std::size_t b) {
    return source.level0_storage_rank(plan.quads[a]) < source.level0_storage_rank(plan.quads[b]);
  });
  for (std::size_t e : plan.scan)
    if (!level0.entry_exact[e]) plan.refine.push_back(e);
  // The quads where the target has the most mass first: their bounds tend to gain the most,
  // so a gene's bound passes the threshold after fewer quads. A gene's quads of one region
  // are one block of memory in a region-grouped source, read in any order within it.
  std::stable_sort(plan.refine.begin(), plan.refine.end(),
                   [&](std::size_t a, std::size_t b) { return plan.target_sum[a] > plan.target_sum[b]; });
  for (const std::int64_t q : plan.quads) {
    plan.supports.push_back(source.strided_supports(q));
    const std::span<const BandSums> all = source.band_sums_of_all_genes(0, q);
    plan.level0_sums.push_back(all.empty() ? nullptr : all.data());
  }
  return plan;
}

class Search {
 public:
  Search(const ExpressionSource& source, const Query& query, QueryStats& stats)
      : source_(source), query_(query), stats_(stats), finest_(plan_finest(source, query, stats)) {
    stats_.region_quads = run_quads(finest_.runs);
    if (query_.level < kFinestLevel) return;  // exhaustive_at_level needs no summaries
    const std::span<const int> levels = source_.summary_levels();
    coarse_.resize(levels.size());
    for (std::size_t i = levels.size(); i-- > 0;)
      coarse_[i] = i + 1 == levels.size() ? plan_from_finest(finest_, levels[i]) : coarsen(coarse_[i + 1], levels[i]);
    if (query_.norm == Norm::l1 && source_.has_nonzero_codes()) sparse_ = plan_sparse(source_, finest_, coarse_[0]);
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

  // The full scan comparing level-`level` quads (Query::level < 5): per level-j quad Q that
  // meets R, the gene's counts X_Q summed over R cap Q against the target's Y_Q on R cap Q
  // (a gene target: its counts; a level target: code = the average of its level-5 codes over
  // R cap Q, rounded halves up; chi-squared: the gene's own cells at the level painted on each
  // level-5 quad). L1 sum_Q |code(X_Q) - code(Y_Q)|, chi-squared sum_Q chi(X_Q, Y_Q).
  QueryResult exhaustive_at_level(int level) {
    const int shift = 2 * (kFinestLevel - level);
    std::vector<std::int32_t> cell_of;  // per region position, its level-j quad's index
    std::int64_t last = -1;
    int cells = 0;
    for (const QuadRange& r : finest_.runs)
      for (std::int64_t q = r.first; q < r.first + r.count; ++q) {
        if ((q >> shift) != last) ++cells;
        last = q >> shift;
        cell_of.push_back(cells - 1);
      }
    const bool l1 = query_.norm == Norm::l1;
    const auto sums_of = [&](int gene, std::vector<CountSums>& x, std::vector<CountSums>* own_at_target) {
      x.assign(cells, {});
      if (own_at_target) own_at_target->assign(cells, {});
      std::size_t at = 0;
      for (const QuadRange& r : finest_.runs) {
        for (const QuadCounts& c : source_.finest_counts(gene, r)) {
          CountSums& sum = x[cell_of[at]];
          sum.count[0] += c.high, sum.count[1] += c.medium, sum.count[2] += c.low, sum.count[3] += c.none;
          if (own_at_target) (*own_at_target)[cell_of[at]].count[3 - finest_.target_codes[at] / kCodesPerLevel] += c.total();
          ++at;
        }
        stats_.finest_bytes_read += r.count * std::int64_t{sizeof(QuadCounts)};
      }
    };
    std::vector<CountSums> target, gene_sums, own;
    std::vector<std::uint8_t> target_codes(cells);
    if (finest_.target_gene >= 0) {
      sums_of(finest_.target_gene, target, nullptr);
      for (int c = 0; c < cells; ++c) target_codes[c] = summed_level_code(target[c]);
    } else {
      std::vector<std::int64_t> code_sum(cells), size(cells);
      for (std::size_t at = 0; at < cell_of.size(); ++at) code_sum[cell_of[at]] += finest_.target_codes[at], ++size[cell_of[at]];
      for (int c = 0; c < cells; ++c) target_codes[c] = static_cast<std::uint8_t>((2 * code_sum[c] + size[c]) / (2 * size[c]));
    }
    std::vector<std::pair<double, int>> errors;
    for (int gene = 0; gene < source_.num_genes(); ++gene) {
      if (gene == finest_.target_gene) continue;
      ++stats_.genes_at_level[level];
      const bool level_target = !l1 && finest_.target_gene < 0;
      sums_of(gene, gene_sums, level_target ? &own : nullptr);
      double error = 0;
      for (int c = 0; c < cells; ++c)
        error += l1 ? std::abs(int{summed_level_code(gene_sums[c])} - int{target_codes[c]})
                    : chi2_distance(as_counts(gene_sums[c]), as_counts(level_target ? own[c] : target[c]));
      errors.emplace_back(error, gene);
    }
    const auto k = std::min<std::size_t>(query_.top_k, errors.size());
    std::partial_sort(errors.begin(), errors.begin() + k, errors.end());
    errors.resize(k);
    return result(errors);
  }

  // Every gene's bound at level 0, then the k genes of smallest bound refined to their
  // errors, whose largest is a threshold; then every other gene in id order (sequential
  // reads), refined stage by stage while its bound does not exceed the threshold of the k
  // best errors found so far (docs/query.md, "The search").
  QueryResult multiresolution() {
    // Stages: coarse_[0] (all genes at once), the finer summary levels up to the first
    // exact one (L1), level 5. A gene target's band sums are not constant on any quad, so
    // finer summary levels bound it hardly better than level 0: they are skipped when level
    // 5 is read sparsely, which costs fewer bytes than they do.
    if (query_.norm == Norm::l1)
      for (std::size_t i = 0; i < coarse_.size(); ++i)
        if (coarse_[i].exact) {
          coarse_.resize(i + 1);
          break;
        }
    final_at_summary_ = query_.norm == Norm::l1 && coarse_.back().exact;
    if (sparse_ && finest_.target_gene >= 0 && !final_at_summary_) coarse_.resize(1);
    const std::vector<double> first = level0_bounds();
    const int genes = source_.num_genes();
    std::vector<std::pair<double, int>> seeds;
    for (int gene = 0; gene < genes; ++gene)
      if (gene != finest_.target_gene) seeds.emplace_back(first[gene], gene);
    const auto k = std::min<std::size_t>(query_.top_k, seeds.size());
    if (k == 0) return result({});
    std::nth_element(seeds.begin(), seeds.begin() + k, seeds.end());
    seeds.resize(k);
    std::sort(seeds.begin(), seeds.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
    TopK best(k);
    for (const auto& [bound, gene] : seeds) best.add(refine(gene, bound, kInfinity), gene);
    std::vector<int> candidates;
    for (int gene = 0, s = 0; gene < genes; ++gene) {
      if (s < static_cast<int>(seeds.size()) && seeds[s].second == gene) {
        ++s;
        continue;
      }
      if (gene != finest_.target_gene && first[gene] <= best.threshold()) candidates.push_back(gene);
    }
    // A gene target's candidates go straight to level 5: in batches, where the source holds
    // the supports at fixed strides (refine_batch keeps pointers to many genes' at once).
    const bool batched = sparse_ && coarse_.size() == 1 && !final_at_summary_ && supports_resident();
    for (std::size_t i = 0; batched && i < candidates.size();) i = refine_batch(candidates, i, first, best);
    for (std::size_t i = 0; !batched && i < candidates.size(); ++i) {
      const int gene = candidates[i];
      if (first[gene] > best.threshold()) continue;
      const double error = refine(gene, first[gene], best.threshold());
      if (error <= best.threshold()) best.add(error, gene);
    }
    return result(best.sorted());
  }

 private:
  static constexpr double kInfinity = std::numeric_limits<double>::infinity();

  // The k smallest (error, gene id) pairs seen.
  class TopK {
   public:
    explicit TopK(std::size_t k) : k_(k) {}
    void add(double error, int gene) {
      const std::pair<double, int> entry{error, gene};
      if (heap_.size() == k_) {
        if (!(entry < heap_.front())) return;
        std::pop_heap(heap_.begin(), heap_.end());
        heap_.pop_back();
      }
      heap_.push_back(entry);
      std::push_heap(heap_.begin(), heap_.end());
    }
    // A gene whose error exceeds this is not among the k best.
    double threshold() const { return heap_.size() < k_ ? kInfinity : heap_.front().first; }
    std::vector<std::pair<double, int>> sorted() const {
      auto out = heap_;
      std::sort(out.begin(), out.end());
      return out;
    }

   private:
    std::size_t k_;
    std::vector<std::pair<double, int>> heap_;
  };

  // The gene's error if its bounds stay at or below `threshold`, else a bound above it.
  double refine(int gene, double level0_bound, double threshold) {
    if (final_at_summary_ && coarse_.size() == 1) return level0_bound;
    double bound = level0_bound;
    for (std::size_t s = 1; s < coarse_.size(); ++s) {
      bound = std::max(bound, coarse_bound(gene, coarse_[s]));
      if (bound > threshold || (final_at_summary_ && s + 1 == coarse_.size())) return bound;
    }
    return std::max(bound, sparse_ ? sparse_error(gene, level0_bound, threshold) : finest_error(gene));
  }

  QueryResult result(const std::vector<std::pair<double, int>>& found) const {
    QueryResult r;
    for (const auto& [error, gene] : found)
      r.matches.push_back({source_.gene_name(gene),
                           query_.norm == Norm::l1 ? error / kCodesPerLevel : error});
    r.stats = stats_;
    return r;
  }

  // sum_{q in R cap Q} |a_q - b_q| for entry e of the sparse plan, in codes, from the
  // gene's support and non-zero codes of that quad.
  std::int64_t sparse_entry_error(int gene, std::size_t e) {
    const SparsePlan& p = *sparse_;
    const NonzeroCodes nz = source_.nonzero_codes(gene, p.quads[e]);
    stats_.finest_bytes_read += static_cast<std::int64_t>(sizeof(std::uint32_t) + kSupportBytes + nz.codes.size_bytes());
    return sparse_quad_error(support(gene, e), nz.codes.data(), p.in_region[e].data(), p.target[e].data());
  }

  static constexpr std::size_t kPrefetchAhead = 16;
  static constexpr std::int64_t kSupportBytes = kSupportWords * sizeof(std::uint64_t);
  template <class T>
  static void prefetch(std::span<const T> data) {
    constexpr std::size_t kLine = 64, kLines = 16;
    const auto* p = reinterpret_cast<const char*>(data.data());
    for (std::size_t l = 0; l < kLines && l * kLine < data.size_bytes(); ++l) __builtin_prefetch(p + l * kLine);
  }

  // The gene's support of entry e (kSupportWords words), at a fixed stride where the source
  // holds the supports so.
  const std::uint64_t* support(int gene, std::size_t e) const {
    const StridedSupports& s = sparse_->supports[e];
    return s.first ? s.first + gene * s.gene_stride_words : source_.nonzero_support(gene, sparse_->quads[e]).data();
  }
  void prefetch_support(int gene, std::size_t e) const {
    const auto* p = reinterpret_cast<const char*>(support(gene, e));
    static_assert(kSupportBytes == 128);
    __builtin_prefetch(p);
    __builtin_prefetch(p + 64);
  }

  // Whether the source holds every gene's supports in place (strided_supports), so that
  // the engine may touch several genes' data at once. A source that decodes one gene at a
  // time into a buffer does not: touching the next gene there decodes it, and the current
  // one again after it.
  bool supports_resident() const {
    return std::all_of(sparse_->supports.begin(), sparse_->supports.end(),
                       [](const StridedSupports& s) { return s.first != nullptr; });
  }

  void prefetch_quad(int gene, std::size_t e) {
    prefetch_support(gene, e);
    prefetch(source_.nonzero_codes(gene, sparse_->quads[e]).codes);
  }

  // A gene's level-0 band sums of entry e, from the quad-major summaries where the source
  // holds them: genes are refined in id order, so neighbours share cache lines there.
  const BandSums& level0_sums(int gene, std::size_t e) const {
    const BandSums* all = sparse_->level0_sums[e];
    return all ? all[gene] : source_.band_sums(gene, 0, {sparse_->quads[e], 1})[0];
  }

  // The gene's level-0 L1 bound on entry e of the level-0 plan and its code sum over that
  // level-0 quad.
  std::pair<std::int64_t, std::int64_t> level0_entry(int gene, std::size_t e) {
    const CoarsePlan& plan = coarse_[0];
    const BandSums& s = level0_sums(gene, e);
    const std::int64_t slack = std::int64_t{kCodesPerLevel} * (plan.full() - plan.in[e]);
    std::int64_t sum = 0;
    for (int i = 0; i < kBands; ++i) sum += band_lower_bound(s.band[i], plan.target_bands[e][i], slack);
    stats_.summary_bytes_read += std::int64_t{sizeof(BandSums)};
    return {sum, std::int64_t{s.band[0]} + s.band[1] + s.band[2]};
  }

  // Entry e's bound from the gene's support (Lemma 5, e inside R), given its level-0 bound,
  // its code sum over the quad and the target's sum over its non-zero quads (`overlap`).
  std::int64_t support_bound(std::size_t e, std::int64_t level0, std::int64_t mass, std::int64_t overlap) const {
    return std::max(level0, sparse_->target_sum[e] - overlap + std::abs(mass - overlap));
  }

  void prefetch_first_quads(int gene) {
    const SparsePlan& p = *sparse_;
    for (std::size_t i = 0; i < std::min(kPrefetchAhead, p.refine.size()); ++i) {
      __builtin_prefetch(&level0_sums(gene, p.refine[i]));
      prefetch_support(gene, p.refine[i]);
    }
  }

  // The level-5 L1 error from sparse codes, refining quad by quad from the gene's level-0
  // bound (Lemma 4): first each quad's support bound (Lemma 5, quads inside R), then its
  // level-5 error; a bound that exceeds `threshold` is returned at once. Entries whose
  // level-0 bound is exact are never read.
  double sparse_error(int gene, double level0_bound, double threshold) {
    ++stats_.genes_at_level[kFinestLevel];
    const SparsePlan& p = *sparse_;
    auto bound = static_cast<std::int64_t>(level0_bound);
    const std::vector<std::size_t>& refine = p.refine;
    support_bound_.assign(refine.size(), 0);
    prefetch_first_quads(gene);
    for (std::size_t i = 0; i < refine.size(); ++i) {
      const std::size_t e = refine[i];
      if (i + kPrefetchAhead < refine.size()) {
        const std::size_t ahead = refine[i + kPrefetchAhead];
        __builtin_prefetch(&level0_sums(gene, ahead));
        if (p.inside[ahead]) prefetch_support(gene, ahead);
      }
      const auto [level0, mass] = level0_entry(gene, e);
      std::int64_t b = level0;
      if (p.inside[e]) {
        b = support_bound(e, level0, mass, masked_sum(support(gene, e), p.target[e].data()));
        stats_.finest_bytes_read += kSupportBytes;
      }
      support_bound_[i] = b;
      bound += b - level0;
      if (static_cast<double>(bound) > threshold) return static_cast<double>(bound);
    }
    return level5_pass(gene, bound, support_bound_.data(), threshold);
  }

  // The rest of sparse_error: from a bound that adds up the quads' bounds `quad_bounds`
  // (in the order of the plan's refine list), each quad's level-5 error in its place.
  double level5_pass(int gene, std::int64_t bound, const std::int64_t* quad_bounds, double threshold) {
    const SparsePlan& p = *sparse_;
    const std::vector<std::size_t>& refine = p.refine;
    for (std::size_t i = 0; i < refine.size(); ++i) {
      // Fetch the next quads' codes (and supports not read above) meanwhile.
      if (i + kPrefetchAhead < refine.size()) {
        const std::size_t ahead = refine[i + kPrefetchAhead];
        prefetch(source_.nonzero_codes(gene, p.quads[ahead]).codes);
        if (!p.inside[ahead]) prefetch_support(gene, ahead);
      }
      bound += sparse_entry_error(gene, refine[i]) - quad_bounds[i];
      if (static_cast<double>(bound) > threshold) break;
    }
    return static_cast<double>(bound);
  }

  // Refines the candidates from candidates[next] on whose level-0 bound does not exceed the
  // threshold, up to kBatch of them, together: quad by quad, each quad's support bound for
  // every gene of the batch still at or below the threshold, so that the quad's target is
  // loaded once for all (masked_sums); then the level-5 pass of those left. The same bounds
  // in the same order as sparse_error, for a gene target (no finer summary levels). Returns
  // the index of the first candidate not taken.
  std::size_t refine_batch(const std::vector<int>& candidates, std::size_t next, const std::vector<double>& first,
                           TopK& best) {
    const SparsePlan& p = *sparse_;
    const std::vector<std::size_t>& refine = p.refine;
    const double threshold = best.threshold();
    batch_.clear();
    for (; next < candidates.size() && batch_.size() < kBatch; ++next)
      if (first[candidates[next]] <= threshold) batch_.push_back(candidates[next]);
    const std::size_t n = batch_.size(), m = refine.size();
    batch_bound_.resize(n);
    batch_quad_bounds_.assign(n * m, 0);
    active_.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      ++stats_.genes_at_level[kFinestLevel];
      batch_bound_[j] = static_cast<std::int64_t>(first[batch_[j]]);
      active_[j] = j;
    }
    if (quad_order_.size() != m) {
      quad_order_.resize(m);
      std::iota(quad_order_.begin(), quad_order_.end(), std::size_t{0});
      quad_gain_.assign(m, 0);
    }
    for (std::size_t step = 0; step < m && !active_.empty(); ++step) {
      const std::size_t r = quad_order_[step], e = refine[r];
      if (step + 1 < m)
        for (std::size_t j : active_) {
          __builtin_prefetch(&level0_sums(batch_[j], refine[quad_order_[step + 1]]));
          if (p.inside[refine[quad_order_[step + 1]]]) prefetch_support(batch_[j], refine[quad_order_[step + 1]]);
        }
      if (p.inside[e]) {
        batch_supports_.clear();
        for (std::size_t j : active_) batch_supports_.push_back(support(batch_[j], e));
        batch_overlaps_.resize(active_.size());
        masked_sums(batch_supports_.data(), active_.size(), p.target[e].data(), batch_overlaps_.data());
        stats_.finest_bytes_read += kSupportBytes * static_cast<std::int64_t>(active_.size());
      }
      std::size_t kept = 0;
      for (std::size_t k = 0; k < active_.size(); ++k) {
        const std::size_t j = active_[k];
        const auto [level0, mass] = level0_entry(batch_[j], e);
        const std::int64_t b = p.inside[e] ? support_bound(e, level0, mass, batch_overlaps_[k]) : level0;
        batch_quad_bounds_[j * m + r] = b;
        batch_bound_[j] += b - level0;
        quad_gain_[r] += b - level0;
        if (static_cast<double>(batch_bound_[j]) <= threshold) active_[kept++] = j;
      }
      active_.resize(kept);
    }
    for (std::size_t j : active_) {
      const double error = level5_pass(batch_[j], batch_bound_[j], &batch_quad_bounds_[j * m], best.threshold());
      if (error <= best.threshold()) best.add(error, batch_[j]);
    }
    // The quads whose support bounds have added the most so far go first in later batches:
    // the genes then pass the threshold after fewer quads. Any order gives the same bounds.
    if (++batches_ % kReorderEvery == 0)
      std::stable_sort(quad_order_.begin(), quad_order_.end(),
                       [&](std::size_t a, std::size_t b) { return quad_gain_[a] > quad_gain_[b]; });
    return next;
  }

  // The level-5 error: L1 in codes (an integer), or chi-squared. The one definition both
  // engines use.
  double finest_error(int gene) {
    if (sparse_) {
      ++stats_.genes_at_level[kFinestLevel];
      const std::vector<std::size_t>& scan = sparse_->scan;
      std::int64_t sum = 0;
      const bool cross_gene_prefetch = supports_resident();
      for (std::size_t i = 0; i < scan.size(); ++i) {
        // Fetch ahead in the order of the scan, into the next gene's first quads where
        // that leaves this gene's data in place.
        const std::size_t ahead = i + kPrefetchAhead;
        if (ahead < scan.size()) prefetch_quad(gene, scan[ahead]);
        else if (cross_gene_prefetch && gene + 1 < source_.num_genes() && ahead - scan.size() < scan.size())
          prefetch_quad(gene + 1, scan[ahead - scan.size()]);
        sum += sparse_entry_error(gene, scan[i]);
      }
      return static_cast<double>(sum);
    }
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

  // Every gene's level-0 bound (0 for the target gene), from quad-major summaries where
  // the source holds them, else gene by gene.
  std::vector<double> level0_bounds() {
    const CoarsePlan& plan = coarse_[0];
    const auto genes = static_cast<std::size_t>(source_.num_genes());
    stats_.genes_at_level[plan.level] += static_cast<std::int64_t>(genes) - (finest_.target_gene >= 0);
    std::vector<double> bounds(genes, 0.0);
    const auto per_gene = [&] {
      for (std::size_t g = 0; g < genes; ++g)
        if (static_cast<int>(g) != finest_.target_gene) bounds[g] = coarse_bound(static_cast<int>(g), plan, false);
    };
    const bool l1 = query_.norm == Norm::l1;
    if (l1 ? source_.band_sums_of_all_genes(0, plan.runs[0].first).size() != genes
           : source_.count_sums_of_all_genes(0, plan.runs[0].first).size() != genes) {
      per_gene();
      return bounds;
    }
    // Per gene and band a sum of at most 85 per level-5 quad of the section.
    GENEATLAS_ASSERT(kCodesPerLevel * quads_at_level(source_.num_level0_quads(), kFinestLevel) <
                         std::numeric_limits<std::int32_t>::max(), "section too large for 32-bit band bounds");
    std::vector<std::int32_t> band_bounds(l1 ? kBands * genes : 0, 0);
    std::size_t at = 0;
    for (const QuadRange& r : plan.runs)
      for (std::int64_t q = r.first; q < r.first + r.count; ++q, ++at) {
        if (l1) {
          const auto s = source_.band_sums_of_all_genes(0, q);
          const std::int32_t slack = kCodesPerLevel * (plan.full() - plan.in[at]);
          add_band_lower_bounds(s.front().band.data(), genes, plan.target_bands[at], slack, band_bounds.data());
          stats_.summary_bytes_read += static_cast<std::int64_t>(s.size_bytes());
        } else {
          const auto s = source_.count_sums_of_all_genes(0, q);
          for (std::size_t g = 0; g < genes; ++g) bounds[g] += chi2_quad_bound(as_counts(s[g]), plan, at);
          stats_.summary_bytes_read += static_cast<std::int64_t>(s.size_bytes());
        }
      }
    for (std::size_t g = 0; g < genes; ++g)
      bounds[g] = l1 ? static_cast<double>(std::int64_t{band_bounds[kBands * g]} + band_bounds[kBands * g + 1] +
                                           band_bounds[kBands * g + 2])
                     : bounds[g] * (1 - kChi2BoundDeflation);
    return bounds;
  }

  // The chi-squared bound of one coarse quad (docs/query.md).
  double chi2_quad_bound(const Counts4& x, const CoarsePlan& plan, std::size_t at) const {
    if (finest_.target_gene >= 0)
      return plan.in[at] == plan.full() ? chi2_distance(x, plan.target_counts[at])
                                        : chi2_distance_lower(x, plan.target_counts[at]);
    return plan.target_level[at] >= 0 ? chi2_to_level(x, Level(plan.target_level[at])) : 0.0;
  }

  double coarse_bound(int gene, const CoarsePlan& plan, bool count = true) {
    if (count) ++stats_.genes_at_level[plan.level];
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
  std::vector<CoarsePlan> coarse_;
  std::optional<SparsePlan> sparse_;
  bool final_at_summary_ = false;
  std::vector<std::int64_t> support_bound_;  // sparse_error's per-quad bounds
  static constexpr std::size_t kBatch = 32;  // refine_batch's genes and its buffers:
  std::vector<int> batch_;
  std::vector<std::int64_t> batch_bound_, batch_quad_bounds_, batch_overlaps_;
  std::vector<std::size_t> active_;
  std::vector<const std::uint64_t*> batch_supports_;
  std::vector<std::size_t> quad_order_;  // refine_batch's order of the refine list
  std::vector<std::int64_t> quad_gain_;  // what each quad's support bound has added in all
  static constexpr int kReorderEvery = 16;  // batches
  int batches_ = 0;
};

}  // namespace

QueryResult run_query(const ExpressionSource& section, const Query& query) {
  if (query.top_k <= 0) throw Error(fmt::format("query: top k must be at least 1, got {}", query.top_k));
  if (query.level < 0 || query.level > kFinestLevel)
    throw Error(fmt::format("query: the comparison level must be 0..{}, got {}", kFinestLevel, query.level));
  QueryStats stats;
  Search search(section, query, stats);
  if (query.level < kFinestLevel) return search.exhaustive_at_level(query.level);
  return query.exhaustive ? search.exhaustive() : search.multiresolution();
}

QueryResult run_query(const ExpressionStore& store, const Query& query) {
  return run_query(store.section(query.section), query);
}

}  // namespace geneatlas::query
