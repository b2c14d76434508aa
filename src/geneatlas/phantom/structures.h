#pragma once
// The anatomy below the atlas's regions, for the phantoms' tissue tint (docs/phantoms.md,
// "Anatomy in the tint"): the CCFv3 annotation at full ontology depth on the atlas
// section's own plane, each structure reduced to what its tint needs.
//
// The CCF data live outside the project (../shared/data/allen_ccf2017); phantoms are made
// without it too, with the regions' tones and the drawn layers only.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/builder/nrrd.h"
#include "geneatlas/builder/ontology.h"
#include "geneatlas/core/geometry.h"

namespace geneatlas::phantom {

// What a structure's unstained tissue looks like.
enum class StructureKind : std::uint8_t {
  kOutside = 0,  // no label
  kGrey,         // grey matter of an atlas region (`region` says which)
  kFibreTract,   // paler
  kVentricle,    // empty
  kCorticalLayer1,  // isocortex layer 1: paler than the layers below
};

// One sagittal plane of structures in the atlas frame: pixel (c, r) covers atlas µm
// [c p, (c + 1) p) x [(rows - r - 1) p, (rows - r) p), p = pixel_um (builder/boundary.h's
// convention).
struct StructureSlice {
  cv::Mat kind;       // CV_8U, StructureKind
  cv::Mat region;     // CV_16S, index of the grey structure's atlas region, -1 for none
  cv::Mat structure;  // CV_32S, the ontology id (for a per-structure tone)
  double pixel_um = 25;
  struct Sample {
    StructureKind kind = StructureKind::kOutside;
    int region = -1;
    std::int32_t structure = 0;
  };
  // The structure at an atlas point (nearest pixel; kOutside off the plane).
  Sample at(const Vec2& atlas_um) const;
};

// The CCF annotation volume and its ontology, loaded once for many sections.
class StructureSource {
 public:
  // Reads `directory`/annotation_25.nrrd and structures.json (Allen CCFv3 2017). Throws
  // geneatlas::Error naming a missing or malformed file.
  explicit StructureSource(const std::filesystem::path& directory);
  // The plane the atlas was built from (its metadata source.x_index, source.image_rows and
  // build.pixel_um, written by the atlas builder); nullopt when the atlas does not say.
  std::optional<StructureSlice> slice_for(const atlas::Atlas& atlas) const;

 private:
  builder::LabelVolume volume_;
  builder::Ontology ontology_;
};

}  // namespace geneatlas::phantom
