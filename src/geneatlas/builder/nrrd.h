#pragma once
// Reading label volumes: NRRD (version <= 5, raw or gzip encoding, uint32 or uint16
// samples, little endian), as the Allen CCFv3 annotation files are distributed.
#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/atlas/atlas.h"

namespace geneatlas::builder {

struct LabelVolume {
  std::array<int, 3> sizes{0, 0, 0};              // first axis fastest
  std::array<double, 3> spacing_um{1.0, 1.0, 1.0};  // from "space directions" or "spacings"
  std::vector<std::uint32_t> labels;              // sizes[0] * sizes[1] * sizes[2]

  std::uint32_t at(int i, int j, int k) const {
    return labels[(static_cast<std::size_t>(k) * sizes[1] + j) * sizes[0] + i];
  }
};

// Largest volume read (voxels): CCFv3 at 10 µm has 1320 x 800 x 1140 = 1.2e9.
inline constexpr std::uint64_t kMaxNrrdVoxels = 1'300'000'000;

// Throws geneatlas::Error naming the file and the header field that is wrong or missing,
// or a volume of more than `max_voxels` (checked from the header before anything is
// allocated or decompressed).
LabelVolume read_nrrd(const std::filesystem::path& file, std::uint64_t max_voxels = kMaxNrrdVoxels);
// The same for a file's bytes; `source` names it in messages.
LabelVolume parse_nrrd(std::span<const std::uint8_t> bytes, const std::string& source,
                       std::uint64_t max_voxels = kMaxNrrdVoxels);

// The sagittal plane of constant first index `x` as a CV_32S image of ontology ids, in
// the atlas orientation (docs/atlas.md): column c is second index sizes[1]-1-c (the
// second axis grows toward anterior on CCFv3, so anterior is left) and row r is third
// index sizes[2]-1-r (the third axis grows dorsal, so dorsal is up). Labels above
// INT32_MAX are rejected. Throws geneatlas::Error when x is outside the volume.
cv::Mat sagittal_slice(const LabelVolume& volume, int x);

// The coronal plane of constant second index `y` as a CV_32S image of ontology ids, seen
// from anterior with dorsal up: column c is first index sizes[0]-1-c (as DeepSlice and
// QuickNII lay out coronal sections of the CCFv3: the image's x runs toward decreasing
// first index) and row r is third index sizes[2]-1-r. Both hemispheres. Throws
// geneatlas::Error when y is outside the volume or a label exceeds INT32_MAX.
cv::Mat coronal_slice(const LabelVolume& volume, int y);

// sagittal_slice or coronal_slice by `plane`; throws geneatlas::Error for Plane::unknown.
cv::Mat plane_slice(const LabelVolume& volume, atlas::Plane plane, int index);

}  // namespace geneatlas::builder
