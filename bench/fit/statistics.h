#pragma once
// Summary statistics shared by the fit report programs.
#include <algorithm>
#include <cstddef>
#include <vector>

namespace geneatlas::bench {

// Nearest-rank percentile, p in [0, 1]; `values` must not be empty.
inline double percentile(std::vector<double> values, double p) {
  std::sort(values.begin(), values.end());
  return values[static_cast<std::size_t>(p * (values.size() - 1) + 0.5)];
}

inline double mean(const std::vector<double>& values) {
  double sum = 0;
  for (double v : values) sum += v;
  return sum / values.size();
}

}  // namespace geneatlas::bench
