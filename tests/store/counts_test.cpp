#include "geneatlas/store/counts.h"

#include <random>

#include <gtest/gtest.h>

#include "geneatlas/core/error.h"

namespace geneatlas::store {
namespace {

TEST(Counts, CoarsenSumsEachQuadTreeBlock) {
  std::mt19937 rng(3);
  CountGrid fine{3, std::vector<CellCounts>(5 * 64)};
  for (auto& c : fine.quads)
    for (auto& v : c) v = rng() % 20;
  for (int level = 0; level <= 3; ++level) {
    const CountGrid coarse = coarsen(fine, level);
    ASSERT_EQ(coarse.num_quads(), 5 << (2 * level));
    // Brute force: a fine quad's ancestor at `level` is found by dropping two bits a level.
    std::vector<CellCounts> expected(coarse.quads.size(), CellCounts{});
    for (int q = 0; q < fine.num_quads(); ++q)
      for (int l = 0; l < kNumLevels; ++l) expected[q >> (2 * (3 - level))][l] += fine.quads[q][l];
    EXPECT_EQ(coarse.quads, expected) << "level " << level;
  }
}

TEST(Counts, CoarsenRejectsBadShapes) {
  const CountGrid grid{2, std::vector<CellCounts>(17)};
  EXPECT_THROW(coarsen(grid, 1), Error);
  const CountGrid ok{2, std::vector<CellCounts>(16)};
  EXPECT_THROW(coarsen(ok, 3), Error);
  EXPECT_THROW(coarsen(ok, -1), Error);
}

TEST(Counts, AverageLevelUsesPaperValues) {
  EXPECT_DOUBLE_EQ(average_level({0, 0, 0, 0}), 0.0);
  EXPECT_DOUBLE_EQ(average_level({1, 0, 0, 0}), 3.0);
  EXPECT_DOUBLE_EQ(average_level({0, 0, 0, 5}), 0.0);
  EXPECT_DOUBLE_EQ(average_level({1, 1, 1, 1}), 1.5);
  EXPECT_EQ(level_value(ExpressionLevel::medium), 2);
}

}  // namespace
}  // namespace geneatlas::store
