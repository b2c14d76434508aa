#include "geneatlas/query/norms.h"

#include <array>
#include <cstdlib>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "geneatlas/core/error.h"

namespace geneatlas::query {
namespace {

TEST(Levels, NamesRoundTripAndUnknownNamesFail) {
  for (Level level : {Level::none, Level::low, Level::medium, Level::high})
    EXPECT_EQ(parse_level(level_name(level)), level);
  EXPECT_EQ(parse_level("HIGH"), Level::high);
  EXPECT_EQ(level_code(Level::medium), 170);
  EXPECT_THROW(parse_level("strong"), Error);
}

TEST(AverageLevelCode, DefinitionIncludingEmptyQuadsAndRounding) {
  EXPECT_EQ(average_level_code({}), 0);  // no cells: no expression detected
  EXPECT_EQ(average_level_code({1, 0, 0, 0}), 255);
  EXPECT_EQ(average_level_code({0, 4, 0, 0}), 170);
  EXPECT_EQ(average_level_code({0, 0, 7, 0}), 85);
  EXPECT_EQ(average_level_code({0, 0, 0, 3}), 0);
  EXPECT_EQ(average_level_code({1, 0, 0, 1}), 128);  // 127.5 rounds up
  EXPECT_EQ(average_level_code({1, 1, 1, 0}), 170);
  EXPECT_EQ(average_level_code({0, 0, 1, 2}), 28);  // 28.33
  EXPECT_EQ(average_level_code({65535, 0, 0, 65535}), 128);
  EXPECT_EQ(summed_level_code(CountSums{{70000, 0, 0, 70000}}), 128);  // beyond 16 bits
  EXPECT_EQ(summed_level_code(CountSums{{0, 0, 1, 2}}), 28);
  EXPECT_EQ(summed_level_code(CountSums{}), 0);
}

TEST(CodeBands, DecompositionIsMonotoneSoL1IsTheSumOverBands) {
  for (int a = 0; a < 256; ++a) {
    const auto ba = code_bands(static_cast<std::uint8_t>(a));
    EXPECT_EQ(ba[0] + ba[1] + ba[2], static_cast<std::uint32_t>(a));
    for (int b = 0; b < 256; ++b) {
      const auto bb = code_bands(static_cast<std::uint8_t>(b));
      std::int64_t sum = 0;
      for (int i = 0; i < kBands; ++i) sum += std::abs(std::int64_t{ba[i]} - std::int64_t{bb[i]});
      ASSERT_EQ(sum, std::abs(a - b)) << a << " " << b;
    }
  }
}

// A coarse quad of n level-5 quads, some in the region, with gene codes and target codes.
struct CoarseCase {
  std::vector<int> gene, target;
  std::vector<bool> in_region;
};

CoarseCase random_case(std::mt19937& rng) {
  std::uniform_int_distribution<int> size(1, 16), code(0, 255), pick(0, 3);
  const std::uint8_t pure[] = {0, 85, 170, 255};
  CoarseCase c;
  const int n = size(rng);
  const int style = pick(rng);
  for (int q = 0; q < n; ++q) {
    // Extremes and pure levels are where bounds are tight, so they are frequent.
    c.gene.push_back(style == 0 ? code(rng) : pure[pick(rng)]);
    c.target.push_back(style == 1 ? code(rng) : pure[style == 2 ? 3 : pick(rng)]);
    c.in_region.push_back(style == 3 || pick(rng) > 0);
  }
  return c;
}

TEST(BandLowerBound, NeverExceedsTheLevel5ErrorAndIsExactForConstantTargets) {
  std::mt19937 rng(7);
  int exact_cases = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    const CoarseCase c = random_case(rng);
    std::int64_t error = 0, bound = 0, inside = 0;
    std::array<std::int64_t, kBands> gene_sum{}, target_sum{};
    std::array<bool, kBands> constant{true, true, true};
    for (std::size_t q = 0; q < c.gene.size(); ++q) {
      const auto g = code_bands(static_cast<std::uint8_t>(c.gene[q]));
      const auto t = code_bands(static_cast<std::uint8_t>(c.target[q]));
      for (int i = 0; i < kBands; ++i) {
        gene_sum[i] += g[i];
        if (c.in_region[q]) {
          target_sum[i] += t[i];
          constant[i] = constant[i] && (t[i] == 0 || t[i] == kCodesPerLevel);
        }
      }
      if (c.in_region[q]) {
        error += std::abs(c.gene[q] - c.target[q]);
        ++inside;
      }
    }
    const std::int64_t outside = static_cast<std::int64_t>(c.gene.size()) - inside;
    bool all_constant = outside == 0;
    for (int i = 0; i < kBands; ++i) {
      bound += band_lower_bound(gene_sum[i], target_sum[i], kCodesPerLevel * outside);
      all_constant = all_constant && constant[i] &&
                     (target_sum[i] == 0 || target_sum[i] == kCodesPerLevel * inside);
    }
    ASSERT_LE(bound, error) << "trial " << trial;
    if (all_constant) {
      ASSERT_EQ(bound, error) << "trial " << trial;
      ++exact_cases;
    }
  }
  EXPECT_GT(exact_cases, 1000);
}

TEST(BandLowerBound, ChildrenOfOppositeLevelsGiveZeroAtTheParent) {
  // Gene high in child 0, none in child 1; target the other way round. Band sums agree,
  // so the bound is 0, and the level-5 error is 2 * 255: a valid, loose bound.
  std::int64_t bound = 0;
  for (int i = 0; i < kBands; ++i) bound += band_lower_bound(85, 85, 0);
  EXPECT_EQ(bound, 0);
}

Counts4 random_counts(std::mt19937& rng) {
  std::uniform_int_distribution<int> pick(0, 4), small(0, 3), large(0, 500);
  Counts4 c{};
  const int style = pick(rng);
  if (style == 0) return c;  // empty quad
  if (style == 1) {           // all cells at one level
    c[small(rng)] = 1 + large(rng);
    return c;
  }
  for (double& x : c) x = style == 2 ? large(rng) : small(rng);
  return c;
}

TEST(Chi2, KnownValues) {
  EXPECT_DOUBLE_EQ(chi2_distance({1, 0, 0, 0}, {0, 1, 0, 0}), 2);
  EXPECT_DOUBLE_EQ(chi2_distance({3, 1, 0, 0}, {3, 1, 0, 0}), 0);
  EXPECT_DOUBLE_EQ(chi2_distance({}, {}), 0);
  EXPECT_DOUBLE_EQ(chi2_to_level({1, 0, 0, 0}, Level::high), 0);
  EXPECT_DOUBLE_EQ(chi2_to_level({0, 0, 0, 1}, Level::high), 2);
  EXPECT_DOUBLE_EQ(chi2_to_level({1, 0, 0, 1}, Level::high), 2 * 2 * 1 / 3.0);
  EXPECT_DOUBLE_EQ(chi2_to_level({}, Level::low), 0);
  // chi2_to_level is the distance to the counts with every cell at the level.
  EXPECT_DOUBLE_EQ(chi2_to_level({2, 3, 1, 4}, Level::medium), chi2_distance({2, 3, 1, 4}, {0, 10, 0, 0}));
}

TEST(Chi2, SummedCountsNeverExceedTheSumOfChildDistances) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> children(1, 16), level(0, 3);
  for (int trial = 0; trial < 100000; ++trial) {
    const int n = children(rng);
    const Level t = Level(level(rng));
    Counts4 x_sum{}, y_sum{}, x_region{}, y_region{};
    double distance = 0, to_level = 0, region_distance = 0;
    for (int q = 0; q < n; ++q) {
      const Counts4 x = random_counts(rng), y = random_counts(rng);
      const bool in_region = level(rng) > 0;
      for (int c = 0; c < 4; ++c) {
        x_sum[c] += x[c];
        y_sum[c] += y[c];
        if (in_region) {
          x_region[c] += x[c];
          y_region[c] += y[c];
        }
      }
      distance += chi2_distance(x, y);
      to_level += chi2_to_level(x, t);
      if (in_region) region_distance += chi2_distance(x, y);
    }
    ASSERT_LE(chi2_distance(x_sum, y_sum), distance * (1 + 1e-12)) << trial;
    ASSERT_LE(chi2_to_level(x_sum, t), to_level * (1 + 1e-12)) << trial;
    ASSERT_LE(chi2_distance_lower(x_sum, y_region), region_distance * (1 + 1e-12)) << trial;
    ASSERT_LE(chi2_distance_lower(x_region, y_region), chi2_distance(x_region, y_region) * (1 + 1e-12));
  }
}

TEST(Chi2, SimpsonCaseIsStillBounded) {
  // Each child's rows are proportional (a test of homogeneity would give 0 per child),
  // the merged rows are not: the statistic of that test is not subadditive, this
  // distance is.
  const Counts4 x1{10, 0, 0, 0}, y1{1, 0, 0, 0}, x2{0, 1, 0, 0}, y2{0, 10, 0, 0};
  EXPECT_LE(chi2_distance({10, 1, 0, 0}, {1, 10, 0, 0}), chi2_distance(x1, y1) + chi2_distance(x2, y2));
}

TEST(SumAbsDiff, MatchesScalarForAllLengthsAndOffsets) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<std::uint8_t> a(300), b(300);
  for (auto& v : a) v = static_cast<std::uint8_t>(byte(rng));
  for (auto& v : b) v = static_cast<std::uint8_t>(byte(rng));
  for (std::size_t offset = 0; offset < 5; ++offset)
    for (std::size_t n = 0; n + offset <= a.size(); n += 7) {
      std::uint64_t pair = 0, constant = 0;
      for (std::size_t i = 0; i < n; ++i) {
        pair += std::abs(a[offset + i] - b[offset + i]);
        constant += std::abs(a[offset + i] - 170);
      }
      ASSERT_EQ(sum_abs_diff(a.data() + offset, b.data() + offset, n), pair) << n;
      ASSERT_EQ(sum_abs_diff(a.data() + offset, std::uint8_t{170}, n), constant) << n;
    }
}

}  // namespace
}  // namespace geneatlas::query

namespace geneatlas::query {
namespace {

TEST(MaskedSum, MatchesAPlainLoopOverTheSetBits) {
  std::mt19937 rng(5);
  std::array<std::uint8_t, kFinestPerLevel0> target{};
  constexpr int kGenes = 7;  // supports summed against one target at once (masked_sums)
  std::array<std::array<std::uint64_t, kSupportWords>, kGenes> supports{};
  for (int trial = 0; trial < 200; ++trial) {
    for (auto& t : target) t = static_cast<std::uint8_t>(rng());
    std::array<const std::uint64_t*, kGenes> pointers{};
    std::array<std::int64_t, kGenes> expected{}, together{};
    for (int g = 0; g < kGenes; ++g) {
      std::array<std::uint64_t, kSupportWords>& support = supports[g];
      for (auto& w : support)
        w = trial == 0 ? ~std::uint64_t{0} : trial == 1 ? 0 : (std::uint64_t{rng()} << 32 | rng()) & (std::uint64_t{rng()} << 32 | rng());
      for (int q = 0; q < kFinestPerLevel0; ++q)
        if ((support[q / 64] >> (q % 64)) & 1) expected[g] += target[q];
      EXPECT_EQ(masked_sum(support.data(), target.data()), expected[g]);
      EXPECT_EQ(masked_sum_portable(support.data(), target.data()), expected[g]);
      pointers[g] = support.data();
    }
    const int n = trial % (kGenes + 1);
    masked_sums(pointers.data(), n, target.data(), together.data());
    for (int g = 0; g < n; ++g) EXPECT_EQ(together[g], expected[g]);
  }
}

// The level-5 L1 error of one level-0 quad from the gene's support and non-zero codes, over a
// region that covers all, none or part of each 64-quad word, against the dense definition.
TEST(SparseQuadError, EqualsTheDenseErrorOverTheRegion) {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<std::uint8_t> a(kFinestPerLevel0), target(kFinestPerLevel0, 0);
    std::array<std::uint64_t, kSupportWords> region{};
    const int density = 1 + trial % 5;  // one non-zero code in 1..5 quads
    for (int q = 0; q < kFinestPerLevel0; ++q) {
      a[q] = rng() % density == 0 ? static_cast<std::uint8_t>(1 + rng() % 255) : 0;
      const int word_mode = (q / 64 + trial) % 3;  // 0 all in, 1 none, 2 random
      if (word_mode == 0 || (word_mode == 2 && rng() % 2 == 0)) {
        region[q / 64] |= std::uint64_t{1} << (q % 64);
        target[q] = static_cast<std::uint8_t>(rng() % 3 == 0 ? 0 : rng() % 256);
      }
    }
    SparseCodes sparse;
    sparse_codes(a, sparse);
    std::int64_t expected = 0;
    for (int q = 0; q < kFinestPerLevel0; ++q)
      if ((region[q / 64] >> (q % 64)) & 1) expected += std::abs(int{a[q]} - int{target[q]});
    EXPECT_EQ(sparse_quad_error(sparse.support_of(0).data(), sparse.of(0).codes.data(), region.data(), target.data()),
              expected)
        << trial;
    EXPECT_EQ(sparse_quad_error_portable(sparse.support_of(0).data(), sparse.of(0).codes.data(), region.data(),
                                         target.data()),
              expected)
        << trial;
  }
}

// Lemma 5 of docs/query.md: for a level-0 quad inside the region, (D - T) + |X - T| with T the
// target's sum over the gene's non-zero quads never exceeds the level-5 L1 error, and equals
// it when the supports are disjoint.
TEST(SupportBound, NeverExceedsTheLevel5ErrorOfAQuad) {
  std::mt19937 rng(8);
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<std::uint8_t> a(kFinestPerLevel0), b(kFinestPerLevel0);
    const int mode = trial % 3;  // 0 random, 1 gene's cells on the target's, 2 disjoint
    for (int q = 0; q < kFinestPerLevel0; ++q) {
      const bool target_cell = rng() % 4 == 0;
      b[q] = target_cell ? static_cast<std::uint8_t>(1 + rng() % 255) : 0;
      const bool gene_cell = mode == 1 ? target_cell : mode == 2 ? !target_cell && rng() % 3 == 0 : rng() % 4 == 0;
      a[q] = gene_cell ? static_cast<std::uint8_t>(1 + rng() % 255) : 0;
    }
    SparseCodes sparse;
    sparse_codes(a, sparse);
    std::int64_t error = 0, d = 0, x = 0;
    for (int q = 0; q < kFinestPerLevel0; ++q) error += std::abs(int{a[q]} - int{b[q]}), d += b[q], x += a[q];
    const std::int64_t t = masked_sum(sparse.support_of(0).data(), b.data());
    const std::int64_t bound = d - t + std::abs(x - t);
    EXPECT_LE(bound, error) << trial;
    if (mode == 2) {
      EXPECT_EQ(bound, error) << trial;
    }
  }
}

TEST(AddBandLowerBounds, EqualsTheScalarBoundForEveryGene) {
  std::mt19937 rng(3);
  for (std::size_t genes : {1u, 15u, 16u, 17u, 100u}) {
    std::vector<std::uint32_t> sums(kBands * genes);
    for (auto& v : sums) v = rng() % 90000;
    const std::array<std::int32_t, kBands> target{static_cast<std::int32_t>(rng() % 90000), 0, 87040};
    const std::int32_t slack = static_cast<std::int32_t>(rng() % 20000);
    std::vector<std::int32_t> acc(kBands * genes, 7);
    add_band_lower_bounds(sums.data(), genes, target, slack, acc.data());
    for (std::size_t j = 0; j < acc.size(); ++j)
      EXPECT_EQ(acc[j], 7 + band_lower_bound(sums[j], target[j % kBands], slack)) << genes << " " << j;
  }
}

}  // namespace
}  // namespace geneatlas::query
