// The ingest manifest CSV reader (pipeline/ingest.h).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "geneatlas/core/error.h"
#include "geneatlas/core/text.h"
#include "geneatlas/pipeline/ingest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace geneatlas;
  try {
    for (const pipeline::IngestJob& job :
         pipeline::parse_manifest({reinterpret_cast<const char*>(data), size}, "/manifests", "fuzz.csv"))
      if (job.gene.empty() || !is_valid_utf8(job.gene) || !(job.pixel_size_um > 0)) __builtin_trap();
  } catch (const Error&) {
  }
  return 0;
}
