#pragma once
// Compact byte encoding of a CountGrid, as stored in the database (docs/store.md).
//
// The quads are cut into chunks of `quads_per_chunk` consecutive quads (1,024 by default:
// at level 5 one chunk per level-0 quad), each compressed on its own, so that a reader can
// fetch the quads of one region without reading or inflating the rest.
//
// Layout (all integers LEB128 varints, 7 bits a byte, low bits first, unless noted):
//   byte 0          format version (1)
//   bytes 1..4      header length H in bytes, little-endian uint32 (includes bytes 0..4)
//   varint          level
//   varint          number of quads n
//   varint          quads_per_chunk c
//   varint x ceil(n / c)   compressed size of each chunk
//   chunks, in order, from byte H on
// A chunk is the zlib stream (RFC 1950, with its Adler-32 check) of four planes, high,
// medium, low, none, each that level's counts of the chunk's quads in quad order written as
// zero-run-length tokens: a count v > 0 is the token 2v, a run of r >= 1 zeros is the
// token 2r - 1. Most quads of a gene have no high/medium/low cells, so those planes
// collapse into a few run tokens; the none plane is small numbers that zlib packs well.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "geneatlas/store/counts.h"

namespace geneatlas::store {

inline constexpr int kDefaultQuadsPerChunk = 1024;

std::vector<std::uint8_t> encode_counts(const CountGrid& grid, int quads_per_chunk = kDefaultQuadsPerChunk);

// An image's counts as the database stores them: the fine grid and every coarser level
// (coarsen), each encoded. Made by whoever holds the counts (encode_levels), so that a
// writer fed by other processes (an ingest under MPI) stores bytes without coarsening or
// compressing anything itself.
struct EncodedCounts {
  int fine_level = 0;
  std::uint64_t total_cells = 0;                  // the same at every level
  std::vector<std::vector<std::uint8_t>> levels;  // levels[j]: encode_counts(coarsen(fine, j))
  bool operator==(const EncodedCounts&) const = default;
};
EncodedCounts encode_levels(const CountGrid& fine);

// Reads `out.size()` bytes at `offset` of an encoded blob (throws geneatlas::Error if it
// cannot), so a blob can be decoded in part from a database without loading it whole.
using ByteReader = std::function<void(std::size_t offset, std::span<std::uint8_t> out)>;

// The header of an encoded blob: what decode_range needs to find a quad's chunk.
struct EncodedLayout {
  int level = 0;
  std::size_t num_quads = 0;
  std::size_t quads_per_chunk = 0;
  std::vector<std::size_t> chunk_offsets;  // num_chunks + 1 entries; the last is the blob size
};

// All decoders throw geneatlas::Error naming `source` when the bytes are not a valid
// encoding (wrong version, truncated, checksum mismatch, trailing data, counts out of range).
EncodedLayout read_layout(const ByteReader& read, std::size_t blob_size, const std::string& source);

// Counts of quads [first, last) (0 <= first <= last <= num_quads), reading only the chunks
// they fall in. Returns last - first tuples.
std::vector<CellCounts> decode_range(const ByteReader& read, const EncodedLayout& layout, std::size_t first,
                                     std::size_t last, const std::string& source);

CountGrid decode_counts(std::span<const std::uint8_t> bytes, const std::string& source = "count blob");

}  // namespace geneatlas::store
