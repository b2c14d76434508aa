#pragma once
// The per-quad pieces of the two norms and their coarse lower bounds (docs/query.md).
#include <array>
#include <cstddef>
#include <cstdint>

#include "geneatlas/query/source.h"

namespace geneatlas::query {

// sum_i |a[i] - b[i]| and sum_i |a[i] - c| over n bytes: the L1 error at level 5 in codes.
std::uint64_t sum_abs_diff(const std::uint8_t* a, const std::uint8_t* b, std::size_t n);
std::uint64_t sum_abs_diff(const std::uint8_t* a, std::uint8_t c, std::size_t n);

// Lower bound of sum_{q in R cap Q} |x_q - d_q| over the level-5 quads q of a coarse quad Q
// for one band, knowing only the gene's band sum X over all of Q (each x_q in [0, 85]),
// the target's band sum D over R cap Q and slack = 85 * (quads of Q outside R):
// max(0, D - X) + max(0, X - D - slack). Equals |X - D| when Q lies inside R.
constexpr std::int64_t band_lower_bound(std::int64_t gene_sum, std::int64_t target_sum,
                                        std::int64_t slack) {
  const std::int64_t below = target_sum - gene_sum;
  const std::int64_t above = gene_sum - target_sum - slack;
  return (below > 0 ? below : 0) + (above > 0 ? above : 0);
}

// acc[3 g + i] += band_lower_bound(sums[3 g + i], target[i], slack) for genes g < genes
// and bands i < 3: one level-0 quad's bounds for every gene at once (sums laid out as
// BandSums by gene). Vectorised where the CPU allows; values must fit 32 bits.
void add_band_lower_bounds(const std::uint32_t* sums, std::size_t genes, const std::array<std::int32_t, kBands>& target,
                           std::int32_t slack, std::int32_t* acc);

// sum of target[64 w + k] over the set bits k of support[w], w < kSupportWords: a target's
// sum over the non-zero quads of a gene in one level-0 quad (SparseCodes::support).
std::int64_t masked_sum(const std::uint64_t* support, const std::uint8_t* target);

// out[j] = masked_sum(supports[j], target) for j < n: one target against many genes' supports
// (the target is loaded once; AVX-512: held in registers).
void masked_sums(const std::uint64_t* const* supports, std::size_t n, const std::uint8_t* target, std::int64_t* out);

// sum over the level-5 quads q of one level-0 quad with bit q of `region` set of |a_q - t_q|,
// where a_q is the gene's code (`codes` holds its non-zero codes in the order of the set bits
// of `support`, SparseCodes) and t_q = target[q]: the level-5 L1 error of the quad in codes.
// AVX-512 (VBMI2): one expanding load, one masked move and one psadbw per 64 quads.
std::int64_t sparse_quad_error(const std::uint64_t* support, const std::uint8_t* codes, const std::uint64_t* region,
                               const std::uint8_t* target);

// The portable loops the two functions above fall back to on CPUs without AVX-512; public
// so that tests check them on every machine.
std::int64_t masked_sum_portable(const std::uint64_t* support, const std::uint8_t* target);
std::int64_t sparse_quad_error_portable(const std::uint64_t* support, const std::uint8_t* codes,
                                        const std::uint64_t* region, const std::uint8_t* target);

// Counts in the order high, medium, low, none (the CountSums order).
using Counts4 = std::array<double, 4>;
Counts4 as_counts(const QuadCounts& c);
Counts4 as_counts(const CountSums& c);
constexpr int count_index(Level level) { return 3 - static_cast<int>(level); }

// Chi-squared distance sum_c (x_c - y_c)^2 / (x_c + y_c), terms with x_c + y_c = 0 are 0.
double chi2_distance(const Counts4& x, const Counts4& y);
// Distance of x to the target that has all of x's N cells at `level`:
// 2 N (N - x_t) / (N + x_t), 0 when N = 0.
double chi2_to_level(const Counts4& x, Level level);
// Lower bound of chi2_distance(x', y) over all 0 <= x' <= x (componentwise): the terms
// with y_c > x_c. Used where a coarse quad is only partly in the region.
double chi2_distance_lower(const Counts4& x, const Counts4& y);

// Relative amount by which chi-squared coarse bounds are lowered so that rounding cannot
// lift them above the computed level-5 error (docs/query.md, "Rounding").
inline constexpr double kChi2BoundDeflation = 1e-9;

}  // namespace geneatlas::query
