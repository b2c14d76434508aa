#pragma once
// Portable random numbers for phantoms: std::mt19937_64 (whose output the standard fixes)
// with distributions written here, because the std distributions differ between standard
// libraries and phantoms must be the same bytes everywhere.
#include <cmath>
#include <cstdint>
#include <random>

namespace geneatlas::phantom {

// splitmix64 finaliser: a well-mixed 64-bit hash, for seeding streams and per-pixel noise.
constexpr std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Seed of an independent stream `purpose` derived from `seed`, so that e.g. turning an
// artefact on does not move the cells.
constexpr std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t purpose) {
  return mix64(mix64(seed) ^ (purpose * 0xd1b54a32d192ed03ULL));
}

// Uniform double in [0, 1) from the top 53 bits of a 64-bit word.
constexpr double unit_double(std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  std::uint64_t bits() { return engine_(); }
  double uniform() { return unit_double(engine_()); }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Integer in [0, n), n > 0 (the bias for n << 2^53 is negligible).
  int below(int n) { return static_cast<int>(uniform() * n); }
  bool chance(double p) { return uniform() < p; }
  // Standard normal (Box-Muller; one value per call, for simplicity over speed).
  double normal() {
    const double u = 1.0 - uniform();  // (0, 1]
    const double v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(6.283185307179586 * v);
  }
  double normal(double mean, double sd) { return mean + sd * normal(); }
  // Poisson by inversion (for the small means used here).
  int poisson(double mean) {
    const double limit = std::exp(-mean);
    double product = uniform();
    int k = 0;
    while (product > limit) {
      product *= uniform();
      ++k;
    }
    return k;
  }

 private:
  std::mt19937_64 engine_;
};

// Cheap independent draws keyed by a 64-bit word (a cell's, a pixel's): the i-th draw is
// a hash of (key, i). Seeding an mt19937_64 per cell would cost more than the cell.
class KeyedDraws {
 public:
  explicit KeyedDraws(std::uint64_t key) : key_(key) {}
  double uniform() { return unit_double(mix64(key_ + counter_++)); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal() {
    const double u = 1.0 - uniform();
    const double v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(6.283185307179586 * v);
  }

 private:
  std::uint64_t key_;
  std::uint64_t counter_ = 0;
};

}  // namespace geneatlas::phantom
