#include "geneatlas/store/encoding.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include <fmt/format.h>
#include <zlib.h>

#include "geneatlas/core/error.h"

namespace geneatlas::store {

namespace {

constexpr std::uint8_t kFormatVersion = 1;
constexpr std::size_t kFixedHeader = 5;  // version byte + uint32 header length
// A grid larger than this is not an atlas mesh (level 7 of 1,000 quads is 16 M quads).
constexpr std::uint64_t kMaxQuads = std::uint64_t{1} << 26;
// Worst case of one quad's four tokens (a 32-bit count takes 5 varint bytes).
constexpr std::size_t kMaxTokenBytesPerQuad = 4 * 5;

void put_varint(std::vector<std::uint8_t>& out, std::uint64_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<std::uint8_t>(v | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<std::uint8_t>(v));
}

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw Error(fmt::format("{}: invalid count encoding: {}", source, what));
}

class VarintReader {
 public:
  VarintReader(std::span<const std::uint8_t> bytes, const std::string& source) : bytes_(bytes), source_(source) {}

  std::uint64_t next() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos_ >= bytes_.size()) fail(source_, "truncated");
      const std::uint8_t b = bytes_[pos_++];
      v |= std::uint64_t{b & 0x7Fu} << shift;
      if ((b & 0x80) == 0) return v;
    }
    fail(source_, "varint longer than 64 bits");
  }
  bool at_end() const { return pos_ == bytes_.size(); }

 private:
  std::span<const std::uint8_t> bytes_;
  const std::string& source_;
  std::size_t pos_ = 0;
};

std::vector<std::uint8_t> chunk_tokens(std::span<const CellCounts> quads) {
  std::vector<std::uint8_t> out;
  out.reserve(quads.size() * 2);
  for (int l = 0; l < kNumLevels; ++l) {
    std::uint64_t zeros = 0;
    for (const CellCounts& c : quads) {
      if (c[l] == 0) {
        ++zeros;
        continue;
      }
      if (zeros > 0) put_varint(out, 2 * zeros - 1);
      zeros = 0;
      put_varint(out, 2 * std::uint64_t{c[l]});
    }
    if (zeros > 0) put_varint(out, 2 * zeros - 1);
  }
  return out;
}

std::vector<std::uint8_t> deflate_bytes(const std::vector<std::uint8_t>& raw) {
  uLongf size = compressBound(raw.size());
  std::vector<std::uint8_t> out(size);
  const int rc = compress2(out.data(), &size, raw.data(), raw.size(), Z_BEST_COMPRESSION);
  GENEATLAS_ASSERT(rc == Z_OK, "zlib compress2 failed");
  out.resize(size);
  return out;
}

// Inflates a whole zlib stream of at most `max_size` bytes; a damaged blob must not make
// us allocate without bound.
std::vector<std::uint8_t> inflate_bytes(std::span<const std::uint8_t> packed, std::size_t max_size,
                                        const std::string& source) {
  std::vector<std::uint8_t> out(max_size);
  z_stream z{};
  if (inflateInit(&z) != Z_OK) fail(source, "zlib init failed");
  z.next_in = const_cast<Bytef*>(packed.data());
  z.avail_in = static_cast<uInt>(packed.size());
  z.next_out = out.data();
  z.avail_out = static_cast<uInt>(out.size());
  const int rc = inflate(&z, Z_FINISH);
  const bool trailing = z.avail_in != 0;
  out.resize(out.size() - z.avail_out);
  inflateEnd(&z);
  if (rc != Z_STREAM_END) fail(source, rc == Z_DATA_ERROR ? "zlib data error" : "zlib stream truncated or too long");
  if (trailing) fail(source, "trailing bytes after a chunk's zlib stream");
  return out;
}

void decode_chunk(std::span<const std::uint8_t> tokens, std::span<CellCounts> quads, const std::string& source) {
  VarintReader reader(tokens, source);
  const std::uint64_t n = quads.size();
  for (int l = 0; l < kNumLevels; ++l) {
    std::uint64_t q = 0;
    while (q < n) {
      const std::uint64_t token = reader.next();
      if (token % 2 == 1) {
        const std::uint64_t run = (token + 1) / 2;
        if (run > n - q) fail(source, "zero run past the chunk's last quad");
        for (std::uint64_t end = q + run; q < end; ++q) quads[q][l] = 0;
      } else {
        const std::uint64_t value = token / 2;
        if (value == 0 || value > std::numeric_limits<std::uint32_t>::max()) fail(source, "count out of range");
        quads[q++][l] = static_cast<std::uint32_t>(value);
      }
    }
  }
  if (!reader.at_end()) fail(source, "more tokens than quads in a chunk");
}

}  // namespace

std::vector<std::uint8_t> encode_counts(const CountGrid& grid, int quads_per_chunk) {
  GENEATLAS_ASSERT(quads_per_chunk > 0, "quads_per_chunk must be positive");
  const std::span<const CellCounts> quads(grid.quads);
  std::vector<std::vector<std::uint8_t>> chunks;
  for (std::size_t first = 0; first < quads.size(); first += quads_per_chunk) {
    const std::size_t count = std::min<std::size_t>(quads_per_chunk, quads.size() - first);
    chunks.push_back(deflate_bytes(chunk_tokens(quads.subspan(first, count))));
  }
  std::vector<std::uint8_t> header(kFixedHeader, 0);
  header[0] = kFormatVersion;
  put_varint(header, static_cast<std::uint64_t>(grid.level));
  put_varint(header, quads.size());
  put_varint(header, static_cast<std::uint64_t>(quads_per_chunk));
  for (const auto& chunk : chunks) put_varint(header, chunk.size());
  const auto header_size = static_cast<std::uint32_t>(header.size());
  for (int i = 0; i < 4; ++i) header[1 + i] = static_cast<std::uint8_t>(header_size >> (8 * i));
  for (const auto& chunk : chunks) header.insert(header.end(), chunk.begin(), chunk.end());
  return header;
}

EncodedLayout read_layout(const ByteReader& read, std::size_t blob_size, const std::string& source) {
  if (blob_size < kFixedHeader) fail(source, "shorter than its header");
  std::uint8_t fixed[kFixedHeader];
  read(0, fixed);
  if (fixed[0] != kFormatVersion) fail(source, fmt::format("format version {} (this build reads {})", fixed[0], kFormatVersion));
  std::uint32_t header_size = 0;
  for (int i = 0; i < 4; ++i) header_size |= std::uint32_t{fixed[1 + i]} << (8 * i);
  if (header_size < kFixedHeader || header_size > blob_size) fail(source, "header length out of range");
  std::vector<std::uint8_t> header(header_size - kFixedHeader);
  read(kFixedHeader, header);

  VarintReader reader(header, source);
  EncodedLayout layout;
  const std::uint64_t level = reader.next();
  const std::uint64_t num_quads = reader.next();
  const std::uint64_t per_chunk = reader.next();
  if (level > 10) fail(source, fmt::format("level {}", level));
  if (num_quads > kMaxQuads) fail(source, fmt::format("{} quads", num_quads));
  if (per_chunk == 0 || per_chunk > kMaxQuads) fail(source, "chunk size out of range");
  layout.level = static_cast<int>(level);
  layout.num_quads = num_quads;
  layout.quads_per_chunk = per_chunk;
  const std::size_t num_chunks = (num_quads + per_chunk - 1) / per_chunk;
  layout.chunk_offsets.reserve(num_chunks + 1);
  std::size_t offset = header_size;
  layout.chunk_offsets.push_back(offset);
  for (std::size_t i = 0; i < num_chunks; ++i) {
    const std::uint64_t size = reader.next();
    if (size > blob_size - offset) fail(source, "chunk past the end of the blob");
    offset += size;
    layout.chunk_offsets.push_back(offset);
  }
  if (!reader.at_end()) fail(source, "header longer than its chunk table");
  if (offset != blob_size) fail(source, "trailing bytes after the last chunk");
  return layout;
}

std::vector<CellCounts> decode_range(const ByteReader& read, const EncodedLayout& layout, std::size_t first,
                                     std::size_t last, const std::string& source) {
  if (first > last || last > layout.num_quads)
    throw Error(fmt::format("{}: quad range [{}, {}) outside 0..{}", source, first, last, layout.num_quads));
  std::vector<CellCounts> out(last - first);
  if (first == last) return out;
  const std::size_t c = layout.quads_per_chunk;
  std::vector<CellCounts> chunk_quads;
  std::vector<std::uint8_t> packed;
  for (std::size_t chunk = first / c; chunk * c < last; ++chunk) {
    const std::size_t chunk_first = chunk * c;
    const std::size_t chunk_count = std::min(c, layout.num_quads - chunk_first);
    packed.resize(layout.chunk_offsets[chunk + 1] - layout.chunk_offsets[chunk]);
    read(layout.chunk_offsets[chunk], packed);
    const std::vector<std::uint8_t> tokens = inflate_bytes(packed, chunk_count * kMaxTokenBytesPerQuad + 16, source);
    chunk_quads.resize(chunk_count);
    decode_chunk(tokens, chunk_quads, source);
    const std::size_t from = std::max(first, chunk_first);
    const std::size_t to = std::min(last, chunk_first + chunk_count);
    std::copy(chunk_quads.begin() + (from - chunk_first), chunk_quads.begin() + (to - chunk_first),
              out.begin() + (from - first));
  }
  return out;
}

CountGrid decode_counts(std::span<const std::uint8_t> bytes, const std::string& source) {
  const ByteReader read = [&](std::size_t offset, std::span<std::uint8_t> out) {
    if (offset > bytes.size() || out.size() > bytes.size() - offset) fail(source, "truncated");
    std::memcpy(out.data(), bytes.data() + offset, out.size());
  };
  const EncodedLayout layout = read_layout(read, bytes.size(), source);
  return CountGrid{layout.level, decode_range(read, layout, 0, layout.num_quads, source)};
}

EncodedCounts encode_levels(const CountGrid& fine) {
  EncodedCounts out{fine.level, 0, std::vector<std::vector<std::uint8_t>>(static_cast<std::size_t>(fine.level) + 1)};
  for (const CellCounts& c : fine.quads) out.total_cells += total(c);
  for (int level = fine.level; level >= 0; --level) out.levels[level] = encode_counts(coarsen(fine, level));
  return out;
}

}  // namespace geneatlas::store
