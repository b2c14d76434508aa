#include "geneatlas/atlas/atlas.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <regex>
#include <sstream>
#include <unordered_set>
#include <utility>

#include <fmt/format.h>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"

namespace geneatlas::atlas {
namespace {

constexpr const char* kFormat = "geneatlas-atlas";
constexpr int kVersion = 1;

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

const nlohmann::json& require(const nlohmann::json& json, const char* key, const std::string& source) {
  auto it = json.find(key);
  if (it == json.end()) throw Error(fmt::format("{}: missing key \"{}\"", source, key));
  return *it;
}

// The list under `key`, refused when it has more than `max_size` entries.
const nlohmann::json& bounded_list(const nlohmann::json& json, const char* key, std::size_t max_size,
                                   const std::string& source) {
  const auto& list = require(json, key, source);
  if (!list.is_array()) throw Error(fmt::format("{}: \"{}\" must be a list", source, key));
  if (list.size() > max_size)
    throw Error(fmt::format("{}: \"{}\" has {} entries, more than the limit of {}", source, key, list.size(), max_size));
  return list;
}

int int_value(const nlohmann::json& value, const std::string& what) {
  return static_cast<int>(json_integer(value, INT32_MIN, INT32_MAX, what));
}

template <std::size_t N>
std::vector<std::array<int, N>> int_tuples(const nlohmann::json& json, const char* key, std::size_t max_size,
                                           const std::string& source) {
  const auto& list = bounded_list(json, key, max_size, source);
  std::vector<std::array<int, N>> out(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) {
    const auto& item = list[i];
    if (!item.is_array() || item.size() != N)
      throw Error(fmt::format("{}: {}[{}] must be a list of {} integers", source, key, i, N));
    for (std::size_t j = 0; j < N; ++j) out[i][j] = int_value(item[j], fmt::format("{}: {}[{}][{}]", source, key, i, j));
  }
  return out;
}

std::vector<int> int_list(const nlohmann::json& json, const char* key, std::size_t max_size, const std::string& source) {
  const auto& list = bounded_list(json, key, max_size, source);
  std::vector<int> out(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) out[i] = int_value(list[i], fmt::format("{}: {}[{}]", source, key, i));
  return out;
}

std::string get_string(const nlohmann::json& json, const char* key, const std::string& source,
                       const std::string& fallback) {
  auto it = json.find(key);
  if (it == json.end()) return fallback;
  if (!it->is_string()) throw Error(fmt::format("{}: \"{}\" must be a string", source, key));
  return it->get<std::string>();
}

// JSON with one line per top-level key, and one line per element of a list of lists or
// objects (vertices, quads, regions): a third smaller than an indented dump, and a changed
// vertex or region is still a one-line difference.
void write_compact_lines(std::ostream& out, const nlohmann::json& json) {
  out << "{";
  const char* separator = "\n";
  for (const auto& [key, value] : json.items()) {
    out << separator << nlohmann::json(key).dump() << ": ";
    separator = ",\n";
    const bool one_per_line = value.is_array() && !value.empty() && (value.front().is_array() || value.front().is_object());
    if (!one_per_line) {
      out << value.dump();
      continue;
    }
    out << "[";
    const char* item_separator = "\n";
    for (const auto& item : value) out << std::exchange(item_separator, ",\n") << item.dump();
    out << "\n]";
  }
  out << "\n}\n";
}

}  // namespace

std::string_view plane_name(Plane plane) {
  switch (plane) {
    case Plane::sagittal: return "sagittal";
    case Plane::coronal: return "coronal";
    case Plane::unknown: break;
  }
  return "";
}

Plane parse_plane(std::string_view text) {
  for (Plane plane : {Plane::sagittal, Plane::coronal})
    if (text == plane_name(plane)) return plane;
  throw Error(fmt::format("plane \"{}\": expected \"sagittal\" or \"coronal\"", text));
}

int Atlas::region_index(int region_id) const {
  for (std::size_t i = 0; i < regions.size(); ++i)
    if (regions[i].id == region_id) return static_cast<int>(i);
  throw Error(fmt::format("atlas \"{}\" has no region with id {}", name, region_id));
}

const Region* Atlas::find_region(std::string_view query) const {
  for (const Region& r : regions)
    if (iequals(r.name, query) || iequals(r.acronym, query)) return &r;
  for (const Region& r : regions)
    for (const OntologyStructure& s : r.covers)
      if (iequals(s.name, query) || iequals(s.acronym, query)) return &r;
  return nullptr;
}

void validate(const Atlas& atlas) {
  static const std::regex colour("#[0-9a-fA-F]{6}");
  std::unordered_set<int> ids;
  std::vector<int> id_list;
  for (std::size_t i = 0; i < atlas.regions.size(); ++i) {
    const Region& r = atlas.regions[i];
    if (!ids.insert(r.id).second)
      throw Error(fmt::format("region table: id {} appears more than once", r.id));
    if (r.name.empty()) throw Error(fmt::format("region table: region {} has no name", r.id));
    if (!std::regex_match(r.color, colour))
      throw Error(fmt::format("region table: region {} ({}) has colour \"{}\", expected #rrggbb",
                              r.id, r.name, r.color));
    id_list.push_back(r.id);
  }
  if (atlas.regions.empty()) throw Error("region table is empty");
  mesh::ValidationOptions options;
  options.known_region_ids = id_list;
  mesh::validate(atlas.mesh, options);
}

nlohmann::json to_json(const Atlas& atlas) {
  nlohmann::json json;
  json["format"] = kFormat;
  json["version"] = kVersion;
  json["section"] = atlas.section;
  json["name"] = atlas.name;
  if (atlas.plane != Plane::unknown) json["plane"] = plane_name(atlas.plane);
  if (atlas.plane_index) json["plane_index"] = *atlas.plane_index;
  json["units"] = atlas.units;
  json["orientation"] = {{"x", atlas.plane == Plane::coronal ? "left" : "posterior"}, {"y", "dorsal"}, {"quads", "counter-clockwise"}};
  json["attribution"] = atlas.attribution;
  json["level"] = atlas.level;
  json["metadata"] = atlas.metadata;
  auto& regions = json["regions"] = nlohmann::json::array();
  for (const Region& r : atlas.regions) {
    nlohmann::json region = {{"id", r.id}, {"name", r.name}, {"acronym", r.acronym}, {"color", r.color}};
    if (r.ontology_id) region["ontology_id"] = *r.ontology_id;
    if (!r.covers.empty()) {
      auto& covers = region["covers"] = nlohmann::json::array();
      for (const auto& s : r.covers) covers.push_back({{"id", s.id}, {"acronym", s.acronym}, {"name", s.name}});
    }
    regions.push_back(std::move(region));
  }
  const mesh::QuadMesh& m = atlas.mesh;
  auto& vertices = json["vertices"] = nlohmann::json::array();
  for (int i = 0; i < m.num_vertices(); ++i) vertices.push_back({m.vertices(i, 0), m.vertices(i, 1)});
  json["quads"] = m.quads;
  json["quad_regions"] = m.quad_regions;
  json["crease_edges"] = m.crease_edges;
  json["crease_vertices"] = m.crease_vertices;
  return json;
}

Atlas atlas_from_json(const nlohmann::json& json, const std::string& source) {
  if (!json.is_object()) throw Error(fmt::format("{}: an atlas must be a JSON object", source));
  if (auto it = json.find("format"); it != json.end() && *it != kFormat)
    throw Error(fmt::format("{}: \"format\" is {}, expected \"{}\"", source, it->dump(), kFormat));
  if (auto it = json.find("version"); it != json.end()) {
    const bool readable = it->is_number_integer() && (it->is_number_unsigned() ? it->get<std::uint64_t>() <= kVersion
                                                                              : it->get<std::int64_t>() <= kVersion);
    if (!readable)
      throw Error(fmt::format("{}: atlas format version {} is newer than this geneatlas reads ({})",
                              source, it->dump(), kVersion));
  }
  Atlas atlas;
  if (auto it = json.find("section"); it != json.end())
    atlas.section = static_cast<int>(json_integer(*it, 0, kMaxSectionNumber, source + ": \"section\""));
  atlas.name = get_string(json, "name", source, "");
  if (auto it = json.find("plane"); it != json.end()) {
    if (!it->is_string()) throw Error(fmt::format("{}: \"plane\" must be \"sagittal\" or \"coronal\"", source));
    try {
      atlas.plane = parse_plane(it->get<std::string>());
    } catch (const Error& e) {
      throw Error(fmt::format("{}: {}", source, e.what()));
    }
  }
  if (auto it = json.find("plane_index"); it != json.end()) {
    atlas.plane_index = static_cast<int>(json_integer(*it, 0, kMaxPlaneIndex, source + ": \"plane_index\""));
  }
  atlas.units = get_string(json, "units", source, "um");
  atlas.attribution = get_string(json, "attribution", source, "");
  if (auto it = json.find("level"); it != json.end())
    atlas.level = static_cast<int>(json_integer(*it, 0, kMaxAtlasLevel, source + ": \"level\""));
  if (auto it = json.find("metadata"); it != json.end()) atlas.metadata = *it;

  const auto& vertices = bounded_list(json, "vertices", kMaxAtlasVertices, source);
  atlas.mesh.vertices.resize(static_cast<Eigen::Index>(vertices.size()), 2);
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const auto& v = vertices[i];
    if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number())
      throw Error(fmt::format("{}: vertices[{}] must be [x, y] numbers", source, i));
    atlas.mesh.vertices(i, 0) = v[0].get<double>();
    atlas.mesh.vertices(i, 1) = v[1].get<double>();
  }
  // A planar quad mesh has at most about one edge per vertex and quad (Euler).
  atlas.mesh.quads = int_tuples<4>(json, "quads", kMaxAtlasQuads, source);
  atlas.mesh.quad_regions = int_list(json, "quad_regions", kMaxAtlasQuads, source);
  atlas.mesh.crease_edges = int_tuples<2>(json, "crease_edges", kMaxAtlasQuads + kMaxAtlasVertices, source);
  atlas.mesh.crease_vertices = int_list(json, "crease_vertices", kMaxAtlasVertices, source);

  const auto& regions = bounded_list(json, "regions", kMaxAtlasQuads, source);
  for (std::size_t i = 0; i < regions.size(); ++i) {
    const auto& r = regions[i];
    const std::string where = fmt::format("{}: regions[{}]", source, i);
    if (!r.is_object()) throw Error(where + " must be an object");
    Region region;
    region.id = int_value(require(r, "id", where), where + ": \"id\"");
    region.name = get_string(r, "name", where, "");
    region.acronym = get_string(r, "acronym", where, "");
    region.color = get_string(r, "color", where, region.color);
    if (auto it = r.find("ontology_id"); it != r.end() && !it->is_null())
      region.ontology_id = json_integer(*it, INT64_MIN, INT64_MAX, where + ": \"ontology_id\"");
    if (auto it = r.find("covers"); it != r.end()) {
      if (!it->is_array()) throw Error(where + ": \"covers\" must be a list");
      for (const auto& s : *it) {
        if (!s.is_object()) throw Error(where + ": \"covers\" entries must be objects");
        OntologyStructure structure;
        if (auto sid = s.find("id"); sid != s.end()) structure.id = json_integer(*sid, INT64_MIN, INT64_MAX, where + ": covers id");
        structure.acronym = get_string(s, "acronym", where, "");
        structure.name = get_string(s, "name", where, "");
        region.covers.push_back(std::move(structure));
      }
    }
    atlas.regions.push_back(std::move(region));
  }
  try {
    validate(atlas);
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", source, e.what()));
  }
  return atlas;
}

Atlas load_atlas(const std::filesystem::path& file) {
  const nlohmann::json json = read_json_file(file);
  if (json.contains("sections"))
    throw Error(fmt::format("{} holds a set of sections; load it with load_atlas_set", file.string()));
  return atlas_from_json(json, file.string());
}

void save_atlas(const Atlas& atlas, const std::filesystem::path& file) {
  std::ofstream out(file);
  if (!out) throw Error(fmt::format("cannot write atlas file {}", file.string()));
  write_compact_lines(out, to_json(atlas));
  if (!out) throw Error(fmt::format("failed writing atlas file {}", file.string()));
}

std::vector<Atlas> load_atlas_set(const std::filesystem::path& path) {
  std::vector<Atlas> set;
  if (std::filesystem::is_directory(path)) {
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(path))
      if (entry.path().extension() == ".json") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) set.push_back(load_atlas(f));
  } else {
    const nlohmann::json json = read_json_file(path);
    if (json.contains("sections")) {
      const auto& sections = json["sections"];
      if (!sections.is_array()) throw Error(fmt::format("{}: \"sections\" must be a list", path.string()));
      for (std::size_t i = 0; i < sections.size(); ++i)
        set.push_back(atlas_from_json(sections[i], fmt::format("{}: sections[{}]", path.string(), i)));
    } else {
      set.push_back(atlas_from_json(json, path.string()));
    }
  }
  if (set.empty()) throw Error(fmt::format("{} holds no atlas sections", path.string()));
  std::stable_sort(set.begin(), set.end(), [](const Atlas& a, const Atlas& b) { return a.section < b.section; });
  return set;
}

}  // namespace geneatlas::atlas
