// The NRRD label volume reader (builder/nrrd.h), with a small voxel limit.
#include <cstddef>
#include <cstdint>

#include "geneatlas/builder/nrrd.h"
#include "geneatlas/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace geneatlas;
  try {
    const builder::LabelVolume volume = builder::parse_nrrd({data, size}, "fuzz.nrrd", 1 << 20);
    if (volume.labels.size() != static_cast<std::size_t>(volume.sizes[0]) * volume.sizes[1] * volume.sizes[2])
      __builtin_trap();
    builder::sagittal_slice(volume, volume.sizes[0] / 2);
  } catch (const Error&) {
  }
  return 0;
}
