#include "geneatlas/query/packed_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/query/memory_source.h"
#include "geneatlas/query/region.h"

namespace geneatlas::query {
namespace {

constexpr char kMagic[8] = {'G', 'A', 'Q', 'P', 'A', 'C', 'K', '4'};
constexpr std::uint32_t kVersion = 4;
constexpr std::uint32_t kWithCounts = 1;

struct Header {
  char magic[8];
  std::uint32_t version, flags, num_level0_quads, num_genes, level_mask, reserved;
  std::uint64_t names_offset, names_bytes, data_offset, gene_bytes, sparse_offset, sparse_bytes;
  std::uint64_t order_offset, supports_offset;
  std::uint64_t unused[4];
};
static_assert(sizeof(Header) == 128);

constexpr std::uint64_t round_up(std::uint64_t v, std::uint64_t to) { return (v + to - 1) / to * to; }

constexpr std::uint64_t kSupportBytes = kSupportWords * sizeof(std::uint64_t);
constexpr std::uint64_t support_bytes_per_gene(std::uint64_t num_level0_quads) { return num_level0_quads * kSupportBytes; }

// Offsets inside one gene's block.
struct Layout {
  std::vector<std::uint64_t> band_offset, count_offset;  // per level 0..4
  std::uint64_t sparse_index = 0, counts = 0, gene_bytes = 0;
};

Layout layout(int n0, std::span<const int> levels, bool with_counts) {
  Layout l;
  l.band_offset.assign(kFinestLevel, 0);
  l.count_offset.assign(kFinestLevel, 0);
  std::uint64_t at = 0;
  for (int level : levels) {
    l.band_offset[level] = at;
    at += quads_at_level(n0, level) * sizeof(BandSums);
  }
  if (with_counts)
    for (int level : levels) {
      l.count_offset[level] = at;
      at += quads_at_level(n0, level) * sizeof(CountSums);
    }
  l.sparse_index = round_up(at, 8);
  at = round_up(l.sparse_index + sizeof(std::uint64_t) + (n0 + 1) * sizeof(std::uint32_t), 8);
  l.counts = at;
  if (with_counts) at += quads_at_level(n0, kFinestLevel) * sizeof(QuadCounts);
  l.gene_bytes = round_up(at, 64);
  return l;
}

std::uint32_t level_mask(std::span<const int> levels) {
  std::uint32_t mask = 0;
  for (int level : levels) mask |= 1u << level;
  return mask;
}

void write_all(int fd, const void* data, std::size_t bytes, std::uint64_t offset,
               const std::filesystem::path& file) {
  const auto* p = static_cast<const char*>(data);
  while (bytes > 0) {
    const ssize_t n = ::pwrite(fd, p, bytes, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw Error(fmt::format("{}: write failed: {}", file.string(), std::strerror(errno)));
    p += n;
    bytes -= static_cast<std::size_t>(n);
    offset += static_cast<std::uint64_t>(n);
  }
}

template <class T>
void write_vector(int fd, const std::vector<T>& v, std::uint64_t offset, const std::filesystem::path& file) {
  write_all(fd, v.data(), v.size() * sizeof(T), offset, file);
}

// `in` (level-0 quads in quad order) with its level-0 quads in the order `order`
// (storage position -> quad).
void to_storage_order(const SparseCodes& in, std::span<const std::int32_t> order, SparseCodes& out) {
  out.offsets.assign(order.size() + 1, 0);
  out.positions.clear();
  out.codes.clear();
  out.support.resize(in.support.size());
  for (std::size_t at = 0; at < order.size(); ++at) {
    const NonzeroCodes nz = in.of(order[at]);
    out.positions.insert(out.positions.end(), nz.positions.begin(), nz.positions.end());
    out.codes.insert(out.codes.end(), nz.codes.begin(), nz.codes.end());
    out.offsets[at + 1] = static_cast<std::uint32_t>(out.codes.size());
    const std::span<const std::uint64_t> support = in.support_of(order[at]);
    std::copy(support.begin(), support.end(), out.support.begin() + static_cast<std::ptrdiff_t>(at * kSupportWords));
  }
}

}  // namespace

PackedFileWriter::PackedFileWriter(const std::filesystem::path& file, const atlas::Atlas& atlas,
                                   std::vector<std::string> gene_names,
                                   std::vector<int> summary_levels, bool with_counts)
    : file_(file), num_level0_quads_(atlas.mesh.num_quads()), order_(region_grouped_order(atlas)),
      summary_levels_(std::move(summary_levels)), with_counts_(with_counts) {
  check_summary_levels(summary_levels_, file.string());
  for (std::size_t i = 0; i < gene_names.size(); ++i) {
    if (gene_names[i].empty() || gene_names[i].find('\n') != std::string::npos)
      throw Error(fmt::format("{}: gene name {} is empty or has a line break", file.string(), i));
    if (i > 0 && !(gene_names[i - 1] < gene_names[i]))
      throw Error(fmt::format("{}: gene names must be unique and ascending (\"{}\" after \"{}\")",
                              file.string(), gene_names[i], gene_names[i - 1]));
  }
  std::string names;
  for (const std::string& name : gene_names) names += name + '\n';
  const Layout l = layout(num_level0_quads_, summary_levels_, with_counts_);
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.version = kVersion;
  h.flags = with_counts_ ? kWithCounts : 0;
  h.num_level0_quads = static_cast<std::uint32_t>(num_level0_quads_);
  h.num_genes = static_cast<std::uint32_t>(gene_names.size());
  h.level_mask = level_mask(summary_levels_);
  h.names_offset = sizeof(Header);
  h.names_bytes = names.size();
  h.order_offset = round_up(h.names_offset + h.names_bytes, 8);
  h.data_offset = round_up(h.order_offset + order_.size() * sizeof(std::int32_t), 4096);
  h.gene_bytes = l.gene_bytes;
  h.supports_offset = h.data_offset + h.num_genes * h.gene_bytes;
  h.sparse_offset = h.supports_offset + h.num_genes * support_bytes_per_gene(h.num_level0_quads);
  supports_offset_ = h.supports_offset;
  data_offset_ = h.data_offset;
  gene_bytes_ = h.gene_bytes;
  num_genes_ = h.num_genes;
  sparse_offset_ = h.sparse_offset;
  std::memcpy(header_.data(), &h, sizeof h);
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd_ < 0) throw Error(fmt::format("{}: cannot create: {}", file.string(), std::strerror(errno)));
  write_all(fd_, &h, sizeof h, 0, file_);
  write_all(fd_, names.data(), names.size(), h.names_offset, file_);
  write_vector(fd_, order_, h.order_offset, file_);
  if (::ftruncate(fd_, static_cast<off_t>(file_bytes())) != 0)
    throw Error(fmt::format("{}: cannot size the file: {}", file.string(), std::strerror(errno)));
}

PackedFileWriter::~PackedFileWriter() {
  if (fd_ < 0) return;
  try {
    finish();
  } catch (const Error&) {  // a destructor cannot report it; the file stays unreadable
  }
}

void PackedFileWriter::finish() {
  if (fd_ < 0) return;
  Header h;
  std::memcpy(&h, header_.data(), sizeof h);
  h.sparse_bytes = sparse_bytes_;
  write_all(fd_, &h, sizeof h, 0, file_);
  if (::ftruncate(fd_, static_cast<off_t>(file_bytes())) != 0)
    throw Error(fmt::format("{}: cannot size the file: {}", file_.string(), std::strerror(errno)));
  const int fd = std::exchange(fd_, -1);
  if (::close(fd) != 0) throw Error(fmt::format("{}: close failed: {}", file_.string(), std::strerror(errno)));
}

std::uint64_t PackedFileWriter::file_bytes() const { return sparse_offset_ + sparse_bytes_; }

void PackedFileWriter::write(int gene, std::span<const QuadCounts> finest) {
  if (gene < 0 || static_cast<std::uint64_t>(gene) >= num_genes_)
    throw Error(fmt::format("{}: gene {} is outside 0..{}", file_.string(), gene, num_genes_ - 1));
  if (static_cast<std::int64_t>(finest.size()) != quads_at_level(num_level0_quads_, kFinestLevel))
    throw Error(fmt::format("{}: gene {} has {} level-5 quads, expected {}", file_.string(), gene,
                            finest.size(), quads_at_level(num_level0_quads_, kFinestLevel)));
  summarize(finest, num_level0_quads_, summaries_);
  const GeneSummaries& s = summaries_;
  const Layout l = layout(num_level0_quads_, summary_levels_, with_counts_);
  const std::uint64_t base = data_offset_ + static_cast<std::uint64_t>(gene) * gene_bytes_;
  for (int level : summary_levels_) {
    write_vector(fd_, s.bands[level], base + l.band_offset[level], file_);
    if (with_counts_) write_vector(fd_, s.counts[level], base + l.count_offset[level], file_);
  }
  sparse_codes(s.codes, sparse_);
  to_storage_order(sparse_, order_, stored_);
  const std::uint64_t position = sparse_bytes_;
  write_all(fd_, &position, sizeof position, base + l.sparse_index, file_);
  write_vector(fd_, stored_.offsets, base + l.sparse_index + sizeof position, file_);
  for (std::size_t at = 0; at < order_.size(); ++at)  // quad-major: after the other genes' of this quad
    write_all(fd_, stored_.support.data() + at * kSupportWords, kSupportBytes,
              supports_offset_ + (at * num_genes_ + static_cast<std::uint64_t>(gene)) * kSupportBytes, file_);
  write_vector(fd_, stored_.positions, sparse_offset_ + position, file_);
  write_vector(fd_, stored_.codes, sparse_offset_ + position + stored_.positions.size() * sizeof(std::uint16_t), file_);
  sparse_bytes_ = round_up(position + stored_.codes.size() * 3, 8);
  if (with_counts_) write_all(fd_, finest.data(), finest.size_bytes(), base + l.counts, file_);
}

PackedFileSource::PackedFileSource(atlas::Atlas atlas, const std::filesystem::path& file)
    : atlas_(std::move(atlas)), file_(file.string()) {
  const int fd = ::open(file.c_str(), O_RDONLY);
  if (fd < 0) throw Error(fmt::format("{}: cannot open: {}", file_, std::strerror(errno)));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || st.st_size < static_cast<off_t>(sizeof(Header))) {
    ::close(fd);
    throw Error(fmt::format("{}: not a packed expression file (too short)", file_));
  }
  map_bytes_ = static_cast<std::size_t>(st.st_size);
  void* map = ::mmap(nullptr, map_bytes_, PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) throw Error(fmt::format("{}: cannot map: {}", file_, std::strerror(errno)));
  map_ = static_cast<const std::byte*>(map);
  Header h;
  std::memcpy(&h, map_, sizeof h);
  const auto fail = [this](const std::string& what) {
    ::munmap(const_cast<std::byte*>(map_), map_bytes_);
    throw Error(fmt::format("{}: {}", file_, what));
  };
  if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0) fail("not a packed expression file");
  if (h.version != kVersion) fail(fmt::format("file version {}, this build reads {}", h.version, kVersion));
  if (static_cast<int>(h.num_level0_quads) != atlas_.mesh.num_quads())
    fail(fmt::format("{} level-0 quads, the atlas has {}", h.num_level0_quads, atlas_.mesh.num_quads()));
  for (int level = 0; level < kFinestLevel; ++level)
    if (h.level_mask & (1u << level)) summary_levels_.push_back(level);
  if (summary_levels_.empty() || summary_levels_.front() != 0 || h.level_mask >> kFinestLevel)
    fail("bad summary level mask");
  with_counts_ = (h.flags & kWithCounts) != 0;
  const Layout l = layout(static_cast<int>(h.num_level0_quads), summary_levels_, with_counts_);
  // Each region lies inside the file; compared without sums that could wrap around.
  const auto inside = [this](std::uint64_t offset, std::uint64_t bytes) {
    return offset <= map_bytes_ && bytes <= map_bytes_ - offset;
  };
  const std::uint64_t support_bytes = support_bytes_per_gene(h.num_level0_quads);
  if (l.gene_bytes != h.gene_bytes || !inside(h.names_offset, h.names_bytes) || !inside(h.data_offset, 0) ||
      h.num_genes > (map_bytes_ - h.data_offset) / (h.gene_bytes + support_bytes) ||
      h.supports_offset != h.data_offset + h.num_genes * h.gene_bytes ||
      h.sparse_offset != h.supports_offset + h.num_genes * support_bytes || !inside(h.sparse_offset, h.sparse_bytes))
    fail("truncated or inconsistent layout");
  const auto* names = reinterpret_cast<const char*>(map_ + h.names_offset);
  for (std::uint64_t at = 0; at < h.names_bytes;) {
    const auto* end = static_cast<const char*>(std::memchr(names + at, '\n', h.names_bytes - at));
    if (!end) fail("gene names are not ended by line breaks");
    names_.emplace_back(names + at, end);
    at = static_cast<std::uint64_t>(end - names) + 1;
  }
  if (names_.size() != h.num_genes) fail("gene name count differs from the header");
  if (h.order_offset % 4 != 0 || h.order_offset > h.data_offset ||
      h.num_level0_quads * sizeof(std::int32_t) > h.data_offset - h.order_offset)
    fail("truncated or inconsistent layout");
  const auto n0 = static_cast<std::int32_t>(h.num_level0_quads);
  std::vector<std::int32_t> order(n0);
  std::memcpy(order.data(), map_ + h.order_offset, n0 * sizeof(std::int32_t));
  rank_.assign(n0, -1);
  for (std::int32_t at = 0; at < n0; ++at) {
    const std::int32_t quad = order[at];
    if (quad < 0 || quad >= n0 || rank_[quad] >= 0) fail("the storage order is not a permutation of the level-0 quads");
    rank_[quad] = at;
  }
  data_offset_ = h.data_offset;
  gene_bytes_ = h.gene_bytes;
  band_offset_ = l.band_offset;
  count_offset_ = l.count_offset;
  sparse_index_offset_ = l.sparse_index;
  counts_offset_ = l.counts;
  supports_ = reinterpret_cast<const std::uint64_t*>(map_ + h.supports_offset);
  sparse_ = map_ + h.sparse_offset;
  for (std::uint32_t g = 0; g < h.num_genes; ++g) {
    const SparseIndex index = sparse_index(static_cast<int>(g));
    std::uint64_t position = 0;
    std::memcpy(&position, index.position, sizeof position);
    std::uint32_t first = 0, last = 0;
    std::memcpy(&first, index.offsets, sizeof first);
    std::memcpy(&last, index.offsets + n0 * sizeof(std::uint32_t), sizeof last);
    if (first != 0 || position % 8 != 0 || position + std::uint64_t{last} * 3 > h.sparse_bytes)
      fail(fmt::format("gene {}: sparse level-5 codes outside the file", g));
    // Each level-0 quad's codes start where the previous one's end (a count per quad).
    std::uint32_t previous = 0;
    for (std::int32_t at = 1; at <= n0; ++at) {
      std::uint32_t offset = 0;
      std::memcpy(&offset, index.offsets + at * sizeof(std::uint32_t), sizeof offset);
      if (offset < previous) fail(fmt::format("gene {}: the offsets of its level-5 codes decrease", g));
      previous = offset;
    }
  }
  build_quad_major_level0(with_counts_);
}

PackedFileSource::~PackedFileSource() { ::munmap(const_cast<std::byte*>(map_), map_bytes_); }

void PackedFileSource::require_counts() const {
  if (!with_counts_)
    throw Error(fmt::format("{}: holds no cell counts, so it answers L1 queries at level 5 only", file_));
}

std::span<const BandSums> PackedFileSource::band_sums(int gene, int level, QuadRange r) const {
  const auto* p = reinterpret_cast<const BandSums*>(gene_data(gene) + band_offset_[level]);
  return {p + r.first, static_cast<std::size_t>(r.count)};
}

std::span<const CountSums> PackedFileSource::count_sums(int gene, int level, QuadRange r) const {
  require_counts();
  const auto* p = reinterpret_cast<const CountSums*>(gene_data(gene) + count_offset_[level]);
  return {p + r.first, static_cast<std::size_t>(r.count)};
}

PackedFileSource::SparseIndex PackedFileSource::sparse_index(int gene) const {
  const std::byte* p = gene_data(gene) + sparse_index_offset_;
  return {p, p + sizeof(std::uint64_t)};
}

NonzeroCodes PackedFileSource::nonzero_codes(int gene, std::int64_t level0_quad) const {
  const SparseIndex index = sparse_index(gene);
  const auto* offsets = reinterpret_cast<const std::uint32_t*>(index.offsets);
  const std::uint32_t total = offsets[atlas_.mesh.num_quads()];
  const std::int32_t at = rank_[level0_quad];
  const std::uint32_t first = offsets[at], count = offsets[at + 1] - first;
  const std::byte* data = sparse_ + *reinterpret_cast<const std::uint64_t*>(index.position);
  const auto* positions = reinterpret_cast<const std::uint16_t*>(data);
  const auto* codes = reinterpret_cast<const std::uint8_t*>(data + total * sizeof(std::uint16_t));
  return {{positions + first, count}, {codes + first, count}};
}

StridedSupports PackedFileSource::strided_supports(std::int64_t level0_quad) const {
  return {supports_ + std::int64_t{rank_[level0_quad]} * num_genes() * kSupportWords, kSupportWords};
}

std::span<const std::uint64_t> PackedFileSource::nonzero_support(int gene, std::int64_t level0_quad) const {
  const StridedSupports all = strided_supports(level0_quad);
  return {all.first + gene * all.gene_stride_words, static_cast<std::size_t>(kSupportWords)};
}

std::span<const std::uint8_t> PackedFileSource::finest_codes(int gene, QuadRange r) const {
  codes_buffer_.assign(static_cast<std::size_t>(r.count), 0);
  for (std::int64_t q0 = r.first / kFinestPerLevel0; q0 * kFinestPerLevel0 < r.first + r.count; ++q0) {
    const NonzeroCodes nz = nonzero_codes(gene, q0);
    for (std::size_t i = 0; i < nz.codes.size(); ++i) {
      const std::int64_t q = q0 * kFinestPerLevel0 + nz.positions[i];
      if (q >= r.first && q < r.first + r.count) codes_buffer_[q - r.first] = nz.codes[i];
    }
  }
  return codes_buffer_;
}

std::span<const QuadCounts> PackedFileSource::finest_counts(int gene, QuadRange r) const {
  require_counts();
  const auto* p = reinterpret_cast<const QuadCounts*>(gene_data(gene) + counts_offset_);
  return {p + r.first, static_cast<std::size_t>(r.count)};
}

}  // namespace geneatlas::query
