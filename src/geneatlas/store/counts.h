#pragma once
// Per-quad cell counts of one gene image (paper sec. 4.1): for every quad of a level-k
// atlas mesh, the number of cells it covers at each of four expression levels.
//
// Quads are in the subdivision hierarchy's quad-tree order, so the level-j summary of a
// level-k grid (j <= k) is a contiguous reduction: quad q at level j sums quads
// q * 4^(k-j) ... (q + 1) * 4^(k-j) - 1 at level k.
#include <array>
#include <cstdint>
#include <vector>

namespace geneatlas::store {

// Expression levels, in the order of a count tuple. The paper's values for the L1 norm
// (eq. 3) are high 3, medium 2, low 1, none 0: level_value().
enum class ExpressionLevel : int { high = 0, medium = 1, low = 2, none = 3 };
inline constexpr int kNumLevels = 4;
constexpr int level_value(ExpressionLevel level) { return 3 - static_cast<int>(level); }
const char* level_name(ExpressionLevel level);

// Cells of one quad at each level, indexed by ExpressionLevel.
using CellCounts = std::array<std::uint32_t, kNumLevels>;

inline std::uint64_t total(const CellCounts& c) {
  return std::uint64_t{c[0]} + c[1] + c[2] + c[3];
}

// The counts of every quad of the level-`level` mesh of a section whose level-0 mesh has
// `quads.size() / 4^level` quads.
struct CountGrid {
  int level = 0;
  std::vector<CellCounts> quads;

  int num_quads() const { return static_cast<int>(quads.size()); }
  bool operator==(const CountGrid&) const = default;
};

// Sums children into parents until `coarse_level` (0 <= coarse_level <= grid.level);
// every count is kept, so totals are equal at all levels. Throws geneatlas::Error when the
// quad count is not a multiple of 4^(grid.level - coarse_level) or the level is out of range.
CountGrid coarsen(const CountGrid& grid, int coarse_level);

// Average expression value (high 3 .. none 0) of a quad's cells; 0 for a quad with none.
double average_level(const CellCounts& c);

}  // namespace geneatlas::store
