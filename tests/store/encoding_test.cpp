#include "geneatlas/store/encoding.h"

#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "store_fakes.h"
#include "geneatlas/core/error.h"

namespace geneatlas::store {
namespace {

CountGrid random_grid(int quads, unsigned seed, std::uint32_t max_count, double zero_fraction) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution zero(zero_fraction);
  CountGrid g{5, std::vector<CellCounts>(quads)};
  for (auto& c : g.quads)
    for (auto& v : c) v = zero(rng) ? 0 : 1 + rng() % max_count;
  return g;
}

TEST(Encoding, RoundTripsVariedGrids) {
  const std::vector<CountGrid> grids = {
      CountGrid{0, {}},
      CountGrid{5, std::vector<CellCounts>(4096)},              // all zeros
      random_grid(1, 1, 5, 0.0),
      random_grid(5000, 2, 3, 0.9),                             // sparse, not a chunk multiple
      random_grid(3000, 3, 4'000'000'000u, 0.1),                // counts near uint32's top
      test::fake_counts(7, 4),
  };
  for (const CountGrid& g : grids) {
    for (int per_chunk : {1, 7, 1024}) {
      EXPECT_EQ(decode_counts(encode_counts(g, per_chunk)), g) << g.num_quads() << " quads, chunk " << per_chunk;
    }
  }
}

TEST(Encoding, RangeDecodeMatchesFullDecodeAndReadsOnlyItsChunks) {
  const CountGrid g = random_grid(10'000, 5, 30, 0.5);
  const auto bytes = encode_counts(g, 1024);
  std::size_t bytes_read = 0;
  const ByteReader read = [&](std::size_t offset, std::span<std::uint8_t> out) {
    ASSERT_LE(offset + out.size(), bytes.size());
    std::memcpy(out.data(), bytes.data() + offset, out.size());
    bytes_read += out.size();
  };
  const EncodedLayout layout = read_layout(read, bytes.size(), "test");
  ASSERT_EQ(layout.chunk_offsets.size(), 11u);
  for (auto [first, last] : std::vector<std::pair<std::size_t, std::size_t>>{
           {0, 0}, {0, 10'000}, {1023, 1025}, {2048, 3072}, {9999, 10'000}, {500, 501}}) {
    bytes_read = 0;
    const auto part = decode_range(read, layout, first, last, "test");
    ASSERT_EQ(part.size(), last - first);
    for (std::size_t q = first; q < last; ++q) ASSERT_EQ(part[q - first], g.quads[q]) << q;
    // Only the chunks the range touches are read.
    std::size_t expected = 0;
    for (std::size_t c = first / 1024; c * 1024 < last; ++c) expected += layout.chunk_offsets[c + 1] - layout.chunk_offsets[c];
    EXPECT_EQ(bytes_read, expected) << first << ".." << last;
  }
  EXPECT_THROW(decode_range(read, layout, 5, 10'001, "test"), Error);
}

TEST(Encoding, RejectsDamagedBytes) {
  const auto bytes = encode_counts(test::fake_counts(4, 9));
  for (std::size_t cut : {std::size_t{0}, std::size_t{3}, std::size_t{9}, bytes.size() / 2, bytes.size() - 1}) {
    EXPECT_THROW(decode_counts(std::span(bytes).first(cut)), Error) << "cut at " << cut;
  }
  auto extra = bytes;
  extra.push_back(0);
  EXPECT_THROW(decode_counts(extra), Error);
  auto version = bytes;
  version[0] = 9;
  EXPECT_THROW(decode_counts(version), Error);
  // Flipping a byte inside a chunk breaks its zlib stream or its Adler-32 check.
  int detected = 0;
  for (std::size_t i = 40; i < bytes.size(); i += 7) {
    auto flipped = bytes;
    flipped[i] ^= 0x5A;
    try {
      if (decode_counts(flipped) != decode_counts(bytes)) ADD_FAILURE() << "undetected change at byte " << i;
    } catch (const Error&) {
      ++detected;
    }
  }
  EXPECT_GT(detected, 0);
}

TEST(Encoding, SparseExpressionIsSmall) {
  // A typical gene: a none count in every quad, expression in a fifth of them.
  const CountGrid g = test::fake_counts(100, 1);  // 102,400 quads at level 5
  const auto bytes = encode_counts(g);
  // Raw uint16 planes would take 8 bytes a quad; the encoding takes well under 2.
  EXPECT_LT(bytes.size(), 2 * g.quads.size());
}

}  // namespace
}  // namespace geneatlas::store
