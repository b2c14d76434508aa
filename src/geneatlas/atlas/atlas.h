#pragma once
// An atlas section: the coarse mesh M0 with its region table and metadata.
// File format: docs/formats.md ("geneatlas-atlas", version 1).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/mesh/quad_mesh.h"

namespace geneatlas::atlas {

// An ontology structure that an atlas region covers, so queries can name the region by
// any of its structures' acronyms or names.
struct OntologyStructure {
  std::int64_t id = 0;
  std::string acronym;
  std::string name;
};

struct Region {
  int id = 0;
  std::string name;
  std::string acronym;
  std::string color = "#808080";  // "#rrggbb"
  std::optional<std::int64_t> ontology_id;
  std::vector<OntologyStructure> covers;
};

// The plane a section was cut in. Sagittal atlases have x toward posterior, coronal ones
// (seen from anterior) x toward decreasing first index of the CCFv3 volume, the animal's
// left in QuickNII's axes; y is dorsal in both (docs/formats.md).
enum class Plane { unknown, sagittal, coronal };

// "sagittal", "coronal", or "" for unknown.
std::string_view plane_name(Plane plane);
// The inverse of plane_name for "sagittal" and "coronal"; throws geneatlas::Error naming
// `text` otherwise.
Plane parse_plane(std::string_view text);

// Limits on an atlas read from JSON (docs/formats.md): larger files are refused before
// their arrays are read. The default sections have about 400 quads and 440 vertices.
inline constexpr int kMaxSectionNumber = 9999;
inline constexpr int kMaxPlaneIndex = 99999;  // a voxel index along the normal of the volume cut
inline constexpr int kMaxAtlasQuads = 200000;
inline constexpr int kMaxAtlasVertices = 400000;
inline constexpr int kMaxAtlasLevel = 10;

struct Atlas {
  int section = 0;          // sagittal 1 (most lateral) .. 11; coronal 101 (anterior) ..; 0 if unnumbered; at most kMaxSectionNumber
  std::string name;         // e.g. "CCFv3 sagittal section 6"
  Plane plane = Plane::unknown;
  // Index of the plane along its normal axis in the label volume it was cut from (the CCFv3
  // annotation_25.nrrd as stored: first index for sagittal, second for coronal), if known.
  std::optional<int> plane_index;
  std::string units = "um";
  std::string attribution;  // credit for the data the atlas was derived from
  int level = 0;            // subdivision level of `mesh` (0 for an M0; > 0 for `subdivide` output)
  nlohmann::json metadata = nlohmann::json::object();  // free-form: provenance, build figures
  mesh::QuadMesh mesh;
  std::vector<Region> regions;

  // Index of the region with this id in `regions`; throws geneatlas::Error if unknown.
  int region_index(int region_id) const;
  // The region whose name, acronym, or any covered structure's name or acronym equals
  // `name` (case-insensitive); nullptr when none does.
  const Region* find_region(std::string_view name) const;
};

// Checks the mesh (mesh::validate, with this region table) and the region table itself
// (unique ids, colours "#rrggbb", non-empty names). Throws geneatlas::Error.
void validate(const Atlas& atlas);

// JSON conversion. from_json validates and throws geneatlas::Error naming the key that is
// missing or malformed; `source` names the input in messages.
nlohmann::json to_json(const Atlas& atlas);
Atlas atlas_from_json(const nlohmann::json& json, const std::string& source = "atlas");

Atlas load_atlas(const std::filesystem::path& file);
void save_atlas(const Atlas& atlas, const std::filesystem::path& file);

// A set of sections: a folder of atlas files, or one file holding {"sections": [...]}
// or a single atlas. Sorted by section number.
std::vector<Atlas> load_atlas_set(const std::filesystem::path& path);

}  // namespace geneatlas::atlas
