// The packed expression file (query/packed_file.h): its header and layout are checked when
// it is opened, then every gene's data is read as a query reads it. The file is written to
// an anonymous in-memory file, since the source maps a path.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_packed_atlas.h"
#include "geneatlas/core/error.h"
#include "geneatlas/query/packed_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace geneatlas;
  static const atlas::Atlas atlas = fuzz::packed_test_atlas();
  const int fd = ::memfd_create("fuzz_packed", 0);
  if (fd < 0 || ::write(fd, data, size) != static_cast<ssize_t>(size)) __builtin_trap();
  try {
    const query::PackedFileSource source(atlas, "/proc/self/fd/" + std::to_string(fd));
    const std::int64_t n0 = atlas.mesh.num_quads();
    for (int gene = 0; gene < source.num_genes(); ++gene) {
      for (const int level : source.summary_levels()) source.band_sums(gene, level, {0, n0 << (2 * level)});
      if (source.finest_codes(gene, {0, n0 * query::kFinestPerLevel0}).size() != static_cast<std::size_t>(n0 * query::kFinestPerLevel0))
        __builtin_trap();
      for (std::int64_t q = 0; q < n0; ++q) {
        const query::NonzeroCodes nz = source.nonzero_codes(gene, q);
        if (nz.positions.size() > static_cast<std::size_t>(query::kFinestPerLevel0) * n0) __builtin_trap();
        source.nonzero_support(gene, q);
      }
    }
  } catch (const Error&) {
  }
  ::close(fd);
  return 0;
}
