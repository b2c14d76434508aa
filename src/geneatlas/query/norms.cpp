#include "geneatlas/query/norms.h"

#include <algorithm>
#include <cstdlib>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

namespace geneatlas::query {
namespace {

#if defined(__SSE2__)
// Four accumulators so that psadbw latency does not bound the loop.
template <class LoadB>
std::uint64_t sad_sse2(const std::uint8_t* a, std::size_t n, LoadB load_b) {
  __m128i acc0 = _mm_setzero_si128(), acc1 = acc0, acc2 = acc0, acc3 = acc0;
  std::size_t i = 0;
  const auto load = [](const std::uint8_t* p) {
    return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  };
  for (; i + 64 <= n; i += 64) {
    acc0 = _mm_add_epi64(acc0, _mm_sad_epu8(load(a + i), load_b(i)));
    acc1 = _mm_add_epi64(acc1, _mm_sad_epu8(load(a + i + 16), load_b(i + 16)));
    acc2 = _mm_add_epi64(acc2, _mm_sad_epu8(load(a + i + 32), load_b(i + 32)));
    acc3 = _mm_add_epi64(acc3, _mm_sad_epu8(load(a + i + 48), load_b(i + 48)));
  }
  for (; i + 16 <= n; i += 16) acc0 = _mm_add_epi64(acc0, _mm_sad_epu8(load(a + i), load_b(i)));
  const __m128i acc = _mm_add_epi64(_mm_add_epi64(acc0, acc1), _mm_add_epi64(acc2, acc3));
  alignas(16) std::uint64_t lanes[2];
  _mm_store_si128(reinterpret_cast<__m128i*>(lanes), acc);
  return lanes[0] + lanes[1];
}
#endif

#if defined(__x86_64__) && defined(__GNUC__)
// One masked load and one psadbw per 64 quads.
__attribute__((target("avx512f,avx512bw"))) std::int64_t masked_sum_avx512(const std::uint64_t* support,
                                                                           const std::uint8_t* target) {
  __m512i acc = _mm512_setzero_si512();
  for (int w = 0; w < kSupportWords; ++w)
    acc = _mm512_add_epi64(acc, _mm512_sad_epu8(_mm512_maskz_loadu_epi8(support[w], target + 64 * w), _mm512_setzero_si512()));
  return _mm512_reduce_add_epi64(acc);
}
#endif

}  // namespace

std::int64_t masked_sum(const std::uint64_t* support, const std::uint8_t* target) {
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool avx512 = __builtin_cpu_supports("avx512bw");
  if (avx512) return masked_sum_avx512(support, target);
#endif
  return masked_sum_portable(support, target);
}

namespace {

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx512f,avx512bw"))) void masked_sums_avx512(const std::uint64_t* const* supports, std::size_t n,
                                                                   const std::uint8_t* target, std::int64_t* out) {
  __m512i t[kSupportWords];
  for (int w = 0; w < kSupportWords; ++w) t[w] = _mm512_loadu_si512(target + 64 * w);
  for (std::size_t j = 0; j < n; ++j) {
    const std::uint64_t* support = supports[j];
    __m512i acc = _mm512_setzero_si512();
    for (int w = 0; w < kSupportWords; ++w)
      acc = _mm512_add_epi64(acc, _mm512_sad_epu8(_mm512_maskz_mov_epi8(support[w], t[w]), _mm512_setzero_si512()));
    out[j] = _mm512_reduce_add_epi64(acc);
  }
}
#endif

}  // namespace

void masked_sums(const std::uint64_t* const* supports, std::size_t n, const std::uint8_t* target, std::int64_t* out) {
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool avx512 = __builtin_cpu_supports("avx512bw");
  if (avx512) return masked_sums_avx512(supports, n, target, out);
#endif
  for (std::size_t j = 0; j < n; ++j) out[j] = masked_sum_portable(supports[j], target);
}

std::int64_t masked_sum_portable(const std::uint64_t* support, const std::uint8_t* target) {
  std::int64_t sum = 0;
  for (int w = 0; w < kSupportWords; ++w)
    for (std::uint64_t bits = support[w]; bits != 0; bits &= bits - 1) sum += target[64 * w + __builtin_ctzll(bits)];
  return sum;
}

namespace {

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx512f,avx512bw,avx512vbmi2"))) std::int64_t sparse_quad_error_avx512(
    const std::uint64_t* support, const std::uint8_t* codes, const std::uint64_t* region, const std::uint8_t* target) {
  const __m512i zero = _mm512_setzero_si512();
  __m512i acc = zero;
  for (int w = 0; w < kSupportWords; ++w) {
    // A masked load and an expansion in registers: the expanding load from memory is slow
    // on some CPUs (microcoded on AMD Zen 4).
    const int n = __builtin_popcountll(support[w]);
    const __mmask64 first_n = n == 64 ? ~__mmask64{0} : (__mmask64{1} << n) - 1;
    const __m512i packed = _mm512_mask_loadu_epi8(zero, first_n, codes);
    const __m512i a = _mm512_mask_mov_epi8(zero, region[w], _mm512_mask_expand_epi8(zero, support[w], packed));
    const __m512i t = _mm512_maskz_loadu_epi8(region[w], target + 64 * w);
    acc = _mm512_add_epi64(acc, _mm512_sad_epu8(a, t));
    codes += n;
  }
  alignas(64) std::int64_t lanes[8];
  _mm512_store_si512(lanes, acc);
  std::int64_t sum = 0;
  for (std::int64_t lane : lanes) sum += lane;
  return sum;
}
#endif

}  // namespace

std::int64_t sparse_quad_error(const std::uint64_t* support, const std::uint8_t* codes, const std::uint64_t* region,
                               const std::uint8_t* target) {
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool vbmi2 = __builtin_cpu_supports("avx512vbmi2") && __builtin_cpu_supports("avx512bw");
  if (vbmi2) return sparse_quad_error_avx512(support, codes, region, target);
#endif
  return sparse_quad_error_portable(support, codes, region, target);
}

std::int64_t sparse_quad_error_portable(const std::uint64_t* support, const std::uint8_t* codes,
                                        const std::uint64_t* region, const std::uint8_t* target) {
  std::int64_t sum = 0;
  for (int w = 0; w < kSupportWords; ++w) {
    const std::uint64_t bits = support[w];
    for (std::uint64_t in = region[w]; in != 0; in &= in - 1) {
      const int k = __builtin_ctzll(in);
      const int a = (bits >> k) & 1 ? codes[__builtin_popcountll(bits & ((std::uint64_t{1} << k) - 1))] : 0;
      sum += std::abs(a - int{target[64 * w + k]});
    }
    codes += __builtin_popcountll(bits);
  }
  return sum;
}

std::uint64_t sum_abs_diff(const std::uint8_t* a, const std::uint8_t* b, std::size_t n) {
  std::uint64_t sum = 0;
  std::size_t i = 0;
#if defined(__SSE2__)
  sum = sad_sse2(a, n & ~std::size_t{15}, [b](std::size_t k) {
    return _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + k));
  });
  i = n & ~std::size_t{15};
#endif
  for (; i < n; ++i) sum += static_cast<std::uint64_t>(std::abs(int{a[i]} - int{b[i]}));
  return sum;
}

std::uint64_t sum_abs_diff(const std::uint8_t* a, std::uint8_t c, std::size_t n) {
  std::uint64_t sum = 0;
  std::size_t i = 0;
#if defined(__SSE2__)
  const __m128i cc = _mm_set1_epi8(static_cast<char>(c));
  sum = sad_sse2(a, n & ~std::size_t{15}, [cc](std::size_t) { return cc; });
  i = n & ~std::size_t{15};
#endif
  for (; i < n; ++i) sum += static_cast<std::uint64_t>(std::abs(int{a[i]} - int{c}));
  return sum;
}

// Compiled for AVX-512, AVX2 and plain x86-64, chosen at load time by the CPU.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
void add_band_lower_bounds(const std::uint32_t* sums, std::size_t genes, const std::array<std::int32_t, kBands>& target,
                           std::int32_t slack, std::int32_t* acc) {
  // Blocks of 16 genes, so that the band of each lane is fixed and the loop vectorises.
  constexpr std::size_t kBlock = 16 * kBands;
  std::int32_t t[kBlock];
  for (std::size_t j = 0; j < kBlock; ++j) t[j] = target[j % kBands];
  const std::size_t n = kBands * genes;
  std::size_t j = 0;
  for (; j + kBlock <= n; j += kBlock)
    for (std::size_t l = 0; l < kBlock; ++l) {
      const auto x = static_cast<std::int32_t>(sums[j + l]);
      acc[j + l] += std::max(t[l] - x, 0) + std::max(x - t[l] - slack, 0);
    }
  for (; j < n; ++j) acc[j] += static_cast<std::int32_t>(band_lower_bound(sums[j], target[j % kBands], slack));
}

Counts4 as_counts(const QuadCounts& c) {
  return {double(c.high), double(c.medium), double(c.low), double(c.none)};
}

Counts4 as_counts(const CountSums& c) {
  return {double(c.count[0]), double(c.count[1]), double(c.count[2]), double(c.count[3])};
}

double chi2_distance(const Counts4& x, const Counts4& y) {
  double sum = 0;
  for (int c = 0; c < 4; ++c) {
    const double s = x[c] + y[c];
    if (s > 0) sum += (x[c] - y[c]) * (x[c] - y[c]) / s;
  }
  return sum;
}

double chi2_to_level(const Counts4& x, Level level) {
  const double cells = x[0] + x[1] + x[2] + x[3];
  if (cells == 0) return 0;
  const double at = x[count_index(level)];
  return 2 * cells * (cells - at) / (cells + at);
}

double chi2_distance_lower(const Counts4& x, const Counts4& y) {
  double sum = 0;
  for (int c = 0; c < 4; ++c)
    if (y[c] > x[c]) sum += (y[c] - x[c]) * (y[c] - x[c]) / (x[c] + y[c]);
  return sum;
}

}  // namespace geneatlas::query
