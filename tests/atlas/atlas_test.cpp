// The atlas JSON format (docs/formats.md): round trips, errors that name the bad key,
// sets of sections, region look-up, and the subdivided atlas.
#include "geneatlas/atlas/atlas.h"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <unistd.h>

#include "geneatlas/atlas/subdivided.h"
#include "geneatlas/core/error.h"
#include "geneatlas_test_config.h"
#include "support/shapes.h"

namespace geneatlas::atlas {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

Atlas figure4_atlas() {
  Atlas a = test::as_atlas(test::figure4(), "figure 4");
  a.section = 6;
  a.attribution = "after Ju et al., figure 4";
  a.metadata = {{"built_by", "test"}, {"quads", 3}};
  a.regions[0].name = "Cerebral cortex";
  a.regions[0].acronym = "CTX";
  a.regions[0].ontology_id = 688;
  a.regions[0].covers = {{315, "Isocortex", "Isocortex"}, {698, "OLF", "Olfactory areas"}};
  a.regions[1].name = "Cerebellum";
  a.regions[1].acronym = "CB";
  return a;
}

void expect_same(const Atlas& a, const Atlas& b) {
  EXPECT_EQ(a.section, b.section);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.units, b.units);
  EXPECT_EQ(a.attribution, b.attribution);
  EXPECT_EQ(a.level, b.level);
  EXPECT_EQ(a.plane, b.plane);
  EXPECT_EQ(a.plane_index, b.plane_index);
  EXPECT_EQ(a.metadata, b.metadata);
  EXPECT_TRUE(a.mesh.vertices == b.mesh.vertices);  // exactly: doubles are written to round-trip
  EXPECT_EQ(a.mesh.quads, b.mesh.quads);
  EXPECT_EQ(a.mesh.quad_regions, b.mesh.quad_regions);
  EXPECT_EQ(a.mesh.crease_edges, b.mesh.crease_edges);
  EXPECT_EQ(a.mesh.crease_vertices, b.mesh.crease_vertices);
  ASSERT_EQ(a.regions.size(), b.regions.size());
  for (std::size_t i = 0; i < a.regions.size(); ++i) {
    const Region &x = a.regions[i], &y = b.regions[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.acronym, y.acronym);
    EXPECT_EQ(x.color, y.color);
    EXPECT_EQ(x.ontology_id, y.ontology_id);
    ASSERT_EQ(x.covers.size(), y.covers.size());
    for (std::size_t j = 0; j < x.covers.size(); ++j) {
      EXPECT_EQ(x.covers[j].id, y.covers[j].id);
      EXPECT_EQ(x.covers[j].acronym, y.covers[j].acronym);
      EXPECT_EQ(x.covers[j].name, y.covers[j].name);
    }
  }
}

// A fresh, empty folder under the system's temporary folder, removed at the end.
class TempFolder {
 public:
  TempFolder() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() /
            fmt::format("geneatlas_{}_{}_{}", info->test_suite_name(), info->name(), ::getpid());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempFolder() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

void write_text(const fs::path& file, const std::string& text) { std::ofstream(file) << text; }

std::string error_of(const nlohmann::json& json) {
  try {
    atlas_from_json(json, "test.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(AtlasJson, RoundTripsEveryField) {
  const Atlas original = figure4_atlas();
  expect_same(atlas_from_json(to_json(original)), original);
  Atlas jittered = test::as_atlas(test::jittered(test::crease_network(), 0.15, 3));
  jittered.mesh.vertices *= 1234.5678;  // micrometres with many digits
  expect_same(atlas_from_json(to_json(jittered)), jittered);
}

TEST(AtlasJson, RoundTripsThroughAFile) {
  const TempFolder folder;
  Atlas original = figure4_atlas();
  save_atlas(original, folder.path() / "figure4.json");
  expect_same(load_atlas(folder.path() / "figure4.json"), original);
  original.plane = Plane::coronal;
  original.plane_index = 266;
  original.mesh.vertices *= 1234.5678;  // micrometres with many digits
  save_atlas(original, folder.path() / "coronal.json");
  expect_same(load_atlas(folder.path() / "coronal.json"), original);
}

TEST(AtlasJson, PlaneAndPlaneIndex) {
  Atlas a = figure4_atlas();
  EXPECT_FALSE(to_json(a).contains("plane")) << "unknown plane: not written";
  EXPECT_FALSE(to_json(a).contains("plane_index"));
  a.plane = Plane::coronal;
  a.plane_index = 306;
  const nlohmann::json json = to_json(a);
  EXPECT_EQ(json["plane"], "coronal");
  EXPECT_EQ(json["plane_index"], 306);
  EXPECT_EQ(json["orientation"]["x"], "left");
  const Atlas back = atlas_from_json(json);
  EXPECT_EQ(back.plane, Plane::coronal);
  EXPECT_EQ(back.plane_index, 306);
  nlohmann::json bad = json;
  bad["plane"] = "axial";
  EXPECT_THAT(error_of(bad), HasSubstr("plane \"axial\""));
  bad["plane"] = 3;
  EXPECT_THAT(error_of(bad), HasSubstr("\"plane\" must be"));
  bad = json;
  bad["plane_index"] = "306";
  EXPECT_THAT(error_of(bad), HasSubstr("\"plane_index\" must be an integer"));
  EXPECT_EQ(parse_plane("sagittal"), Plane::sagittal);
  EXPECT_THROW(parse_plane(""), Error);
}

TEST(AtlasJson, WritesTheDocumentedKeys) {
  const nlohmann::json json = to_json(figure4_atlas());
  for (const char* key : {"format", "version", "section", "name", "units", "orientation", "attribution",
                          "level", "metadata", "regions", "vertices", "quads", "quad_regions",
                          "crease_edges", "crease_vertices"})
    EXPECT_TRUE(json.contains(key)) << key;
  EXPECT_EQ(json["format"], "geneatlas-atlas");
  EXPECT_EQ(json["version"], 1);
  EXPECT_EQ(json["units"], "um");
  EXPECT_EQ(json["orientation"], (nlohmann::json{{"x", "posterior"}, {"y", "dorsal"}, {"quads", "counter-clockwise"}}));
  EXPECT_EQ(json["regions"][0]["color"], "#e41a1c");
  EXPECT_EQ(json["regions"][0]["ontology_id"], 688);
  EXPECT_FALSE(json["regions"][1].contains("ontology_id"));
  EXPECT_FALSE(json["regions"][1].contains("covers"));
}

TEST(AtlasJson, ReadsAMinimalAtlasWrittenByAnotherTool) {
  // Only the required keys: one unit quad, its four edges creased.
  const auto json = nlohmann::json::parse(R"({
    "vertices": [[0, 0], [100, 0], [100, 50], [0, 50]],
    "quads": [[0, 1, 2, 3]],
    "quad_regions": [7],
    "crease_edges": [[0, 1], [1, 2], [2, 3], [3, 0]],
    "crease_vertices": [0, 1, 2, 3],
    "regions": [{"id": 7, "name": "brain"}]
  })");
  const Atlas a = atlas_from_json(json);
  EXPECT_EQ(a.units, "um");
  EXPECT_EQ(a.level, 0);
  EXPECT_EQ(a.regions[0].color, "#808080");
  EXPECT_EQ(a.mesh.vertices(2, 0), 100);
}

TEST(AtlasJson, ReadsTheExampleInTheFormatDocumentation) {
  std::ifstream doc(fs::path(test::kSourceDir) / "docs" / "formats.md");
  ASSERT_TRUE(doc) << "docs/formats.md is missing";
  const std::string text((std::istreambuf_iterator<char>(doc)), std::istreambuf_iterator<char>());
  const std::size_t begin = text.find("```json\n", text.find("### Example"));
  ASSERT_NE(begin, std::string::npos);
  const std::size_t end = text.find("```", begin + 8);
  const Atlas a = atlas_from_json(nlohmann::json::parse(text.substr(begin + 8, end - begin - 8)), "formats.md");
  EXPECT_EQ(a.mesh.num_quads(), 3);
  EXPECT_EQ(a.mesh.crease_edges.size(), 8u);
  EXPECT_EQ(a.mesh.crease_vertices, std::vector<int>{0});
  EXPECT_EQ(a.find_region("isocortex")->acronym, "CTX");
  EXPECT_EQ(a.units, "um");
}

TEST(AtlasJson, NamesMissingAndMalformedKeys) {
  const nlohmann::json good = to_json(figure4_atlas());
  for (const char* key : {"vertices", "quads", "quad_regions", "crease_edges", "crease_vertices", "regions"}) {
    nlohmann::json json = good;
    json.erase(key);
    EXPECT_THAT(error_of(json), HasSubstr(fmt::format("test.json: missing key \"{}\"", key)));
  }
  auto with = [&](const char* key, nlohmann::json value) {
    nlohmann::json json = good;
    json[key] = std::move(value);
    return error_of(json);
  };
  EXPECT_THAT(with("vertices", 3), HasSubstr("\"vertices\" must be a list"));
  EXPECT_THAT(with("vertices", {{0, 0}, {1}}), HasSubstr("vertices[1] must be [x, y] numbers"));
  EXPECT_THAT(with("quads", {{0, 1, 2}}), HasSubstr("quads[0] must be a list of 4 integers"));
  EXPECT_THAT(with("quads", {{0, 1, 2, "3"}}), HasSubstr("quads[0][3] must be an integer"));
  EXPECT_THAT(with("quad_regions", {0, 1.5, 1}), HasSubstr("quad_regions[1] must be an integer"));
  EXPECT_THAT(with("crease_edges", {{0, 1, 2}}), HasSubstr("crease_edges[0] must be a list of 2 integers"));
  EXPECT_THAT(with("crease_vertices", "0"), HasSubstr("\"crease_vertices\" must be a list"));
  EXPECT_THAT(with("regions", {{{"name", "x"}}}), HasSubstr("regions[0]: missing key \"id\""));
  EXPECT_THAT(with("regions", {1}), HasSubstr("regions[0] must be an object"));
  EXPECT_THAT(with("section", "six"), HasSubstr("\"section\" must be an integer"));
  EXPECT_THAT(with("name", 6), HasSubstr("\"name\" must be a string"));
  EXPECT_THAT(with("format", "obj"), HasSubstr("\"format\" is \"obj\", expected \"geneatlas-atlas\""));
  EXPECT_THAT(error_of(nlohmann::json::array()), HasSubstr("an atlas must be a JSON object"));
}

TEST(AtlasJson, RefusesANewerVersion) {
  nlohmann::json json = to_json(figure4_atlas());
  json["version"] = 2;
  EXPECT_THAT(error_of(json), HasSubstr("atlas format version 2 is newer than this geneatlas reads (1)"));
}

TEST(AtlasJson, ValidatesTheMeshAndTheRegionTable) {
  nlohmann::json json = to_json(figure4_atlas());
  json["quad_regions"][0] = 5;
  EXPECT_THAT(error_of(json), HasSubstr("test.json: "));
  EXPECT_THAT(error_of(json), HasSubstr("region id 5"));
  json = to_json(figure4_atlas());
  json["regions"][1]["id"] = 0;
  EXPECT_THAT(error_of(json), HasSubstr("region table: id 0 appears more than once"));
  json = to_json(figure4_atlas());
  json["regions"][1]["color"] = "red";
  EXPECT_THAT(error_of(json), HasSubstr("has colour \"red\", expected #rrggbb"));
  json = to_json(figure4_atlas());
  json["regions"][1]["name"] = "";
  EXPECT_THAT(error_of(json), HasSubstr("region 1 has no name"));
  json = to_json(figure4_atlas());
  json["crease_edges"].erase(0);  // a boundary edge
  EXPECT_THAT(error_of(json), HasSubstr("is not a crease edge"));
}

// Issue 19: integers that wrapped, sections out of range, geometry that is not a planar mesh.
TEST(AtlasJson, RefusesIntegersThatDoNotFitAndSectionsOutOfRange) {
  const nlohmann::json good = to_json(figure4_atlas());
  nlohmann::json json = good;
  json["quads"][0][0] = 4294967296u;  // 2^32: get<int> made it vertex 0
  EXPECT_THAT(error_of(json), HasSubstr("test.json: quads[0][0] = 4294967296 is outside [-2147483648, 2147483647]"));
  json = good;
  json["section"] = 1000000000000;  // was -727379968
  EXPECT_THAT(error_of(json), HasSubstr("\"section\" = 1000000000000 is outside [0, 9999]"));
  json["section"] = -3;
  EXPECT_THAT(error_of(json), HasSubstr("\"section\" = -3 is outside [0, 9999]"));
  json["section"] = 1e12;  // a JSON float, whatever its value
  EXPECT_THAT(error_of(json), HasSubstr("\"section\" must be an integer"));
  json = good;
  json["regions"][0]["id"] = 2147483648u;
  EXPECT_THAT(error_of(json), HasSubstr("regions[0]: \"id\" = 2147483648 is outside"));
  json = good;
  json["level"] = "deep";
  EXPECT_THAT(error_of(json), HasSubstr("\"level\" must be an integer"));
  json["version"] = 18446744073709551615u;  // as an int it would read as -1, an old version
  EXPECT_THAT(error_of(json), HasSubstr("is newer than this geneatlas reads"));
}

TEST(AtlasJson, RefusesBowTiesAndOverlappingQuads) {
  // A bow-tie: edges 1-2 and 3-0 cross at (4/7, 12/7); its signed area is +3, as the
  // bigger lobe runs counter-clockwise, so the area checks alone accepted it.
  mesh::QuadMesh tie;
  tie.vertices.resize(4, 2);
  tie.vertices << 0, 0, 4, 0, 0, 2, 1, 3;
  tie.quads = {{0, 1, 2, 3}};
  tie.quad_regions = {0};
  tie.crease_edges = {{0, 1}, {1, 2}, {2, 3}, {3, 0}};
  ASSERT_DOUBLE_EQ(signed_quad_area(tie.vertex(0), tie.vertex(1), tie.vertex(2), tie.vertex(3)), 3.0);
  EXPECT_THAT(error_of(to_json(test::as_atlas(tie))), HasSubstr("quad 0 crosses itself"));
  // Two counter-clockwise unit squares sharing no edge, one shifted by (0.2, 0.2): the
  // mesh covers 0.64 of the plane twice.
  mesh::QuadMesh twice;
  twice.vertices.resize(8, 2);
  twice.vertices << 0, 0, 1, 0, 1, 1, 0, 1, 0.2, 0.2, 1.2, 0.2, 1.2, 1.2, 0.2, 1.2;
  twice.quads = {{0, 1, 2, 3}, {4, 5, 6, 7}};
  twice.quad_regions = {0, 0};
  twice.crease_edges = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6}, {6, 7}, {7, 4}};
  EXPECT_THAT(error_of(to_json(test::as_atlas(twice))), HasSubstr("quads 0 and 1 overlap"));
  twice.vertices.bottomRows(4).col(0).array() += 1.0;  // moved clear of the first: two valid islands
  EXPECT_EQ(error_of(to_json(test::as_atlas(twice))), "");
}

TEST(AtlasJson, NestingAndNumbersBeyondJsonLimitsNameTheFile) {
  const TempFolder folder;
  nlohmann::json json = to_json(figure4_atlas());
  std::string text = json.dump();
  // metadata nested 100,000 deep: copying or printing it would overflow the stack.
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  text.replace(text.find("\"metadata\":") + 11, json["metadata"].dump().size(), deep);
  write_text(folder.path() / "deep.json", text);
  EXPECT_THAT([&] { load_atlas(folder.path() / "deep.json"); },
              ::testing::ThrowsMessage<Error>(HasSubstr("deep.json: JSON nests deeper than 64 levels")));
  write_text(folder.path() / "huge.json", R"({"section": 1e999})");
  EXPECT_THAT([&] { load_atlas(folder.path() / "huge.json"); },
              ::testing::ThrowsMessage<Error>(HasSubstr("huge.json: not valid JSON")));
  EXPECT_THAT([&] { load_atlas(folder.path()); }, ::testing::ThrowsMessage<Error>(HasSubstr("is a folder")));
}

TEST(AtlasJson, RefusesMoreQuadsThanTheLimitBeforeReadingThem) {
  nlohmann::json json = to_json(figure4_atlas());
  json["quads"] = nlohmann::json::array();
  for (int i = 0; i <= kMaxAtlasQuads; ++i) json["quads"].push_back(0);
  EXPECT_THAT(error_of(json), HasSubstr("\"quads\" has 200001 entries, more than the limit of 200000"));
}

TEST(SubdividedAtlas, RefusesASubdivisionBeyondTheMemoryLimitBeforeWork) {
  const Atlas a = figure4_atlas();
  EXPECT_GT(subdivided_atlas_bytes(a, 7), subdivided_atlas_bytes(a, 6) * 3);
  EXPECT_THAT([&] { subdivided_atlas(a, 7, 1'000'000); },
              ::testing::ThrowsMessage<Error>(HasSubstr("level 7 of atlas \"figure 4\" (3 quads) has 49152 quads")));
  EXPECT_NO_THROW(subdivided_atlas(a, 2, 1'000'000));
}

TEST(AtlasFiles, ReportBadJsonAndMissingFiles) {
  const TempFolder folder;
  write_text(folder.path() / "broken.json", "{\"vertices\": [");
  EXPECT_THROW(
      try { load_atlas(folder.path() / "broken.json"); } catch (const Error& e) {
        EXPECT_THAT(e.what(), HasSubstr("broken.json: not valid JSON"));
        throw;
      },
      Error);
  EXPECT_THROW(load_atlas(folder.path() / "absent.json"), Error);
}

TEST(AtlasSet, LoadsAFolderSortedBySection) {
  const TempFolder folder;
  Atlas a = figure4_atlas(), b = figure4_atlas(), c = figure4_atlas();
  a.section = 9;
  b.section = 2;
  c.section = 5;
  save_atlas(a, folder.path() / "a.json");
  save_atlas(b, folder.path() / "b.json");
  save_atlas(c, folder.path() / "c.json");
  write_text(folder.path() / "README.txt", "not an atlas");
  const auto set = load_atlas_set(folder.path());
  ASSERT_EQ(set.size(), 3u);
  EXPECT_EQ(set[0].section, 2);
  EXPECT_EQ(set[1].section, 5);
  EXPECT_EQ(set[2].section, 9);
}

TEST(AtlasSet, LoadsASectionsFileAndASingleAtlasFile) {
  const TempFolder folder;
  Atlas a = figure4_atlas(), b = test::as_atlas(test::t_junction(4), "t");
  a.section = 4;
  b.section = 1;
  write_text(folder.path() / "set.json", nlohmann::json{{"sections", {to_json(a), to_json(b)}}}.dump());
  const auto set = load_atlas_set(folder.path() / "set.json");
  ASSERT_EQ(set.size(), 2u);
  EXPECT_EQ(set[0].name, "t");
  expect_same(set[1], a);
  EXPECT_THROW(
      try { load_atlas(folder.path() / "set.json"); } catch (const Error& e) {
        EXPECT_THAT(e.what(), HasSubstr("holds a set of sections; load it with load_atlas_set"));
        throw;
      },
      Error);
  save_atlas(a, folder.path() / "one.json");
  EXPECT_EQ(load_atlas_set(folder.path() / "one.json").size(), 1u);
}

TEST(AtlasSet, NamesTheBadSectionAndRefusesAnEmptySet) {
  const TempFolder folder;
  nlohmann::json bad = to_json(figure4_atlas());
  bad.erase("quads");
  write_text(folder.path() / "set.json", nlohmann::json{{"sections", {to_json(figure4_atlas()), bad}}}.dump());
  try {
    load_atlas_set(folder.path() / "set.json");
    ADD_FAILURE() << "a bad section was accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("sections[1]: missing key \"quads\""));
  }
  write_text(folder.path() / "list.json", R"({"sections": 3})");
  EXPECT_THROW(load_atlas_set(folder.path() / "list.json"), Error);
  const fs::path empty = folder.path() / "empty";
  fs::create_directories(empty);
  try {
    load_atlas_set(empty);
    ADD_FAILURE() << "an empty folder was accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("holds no atlas sections"));
  }
}

TEST(FindRegion, MatchesNameAcronymOrCoveredStructureIgnoringCase) {
  const Atlas a = figure4_atlas();
  ASSERT_NE(a.find_region("cerebral CORTEX"), nullptr);
  EXPECT_EQ(a.find_region("cerebral CORTEX")->id, 0);
  EXPECT_EQ(a.find_region("ctx")->id, 0);
  EXPECT_EQ(a.find_region("cb")->id, 1);
  EXPECT_EQ(a.find_region("isocortex")->id, 0);
  EXPECT_EQ(a.find_region("olfactory AREAS")->id, 0);
  EXPECT_EQ(a.find_region("olf")->id, 0);
  EXPECT_EQ(a.find_region("hippocampus"), nullptr);
  EXPECT_EQ(a.find_region("cerebral"), nullptr);  // whole names only
}

TEST(FindRegion, PrefersARegionsOwnNameOverAnotherRegionsCoveredStructure) {
  Atlas a = figure4_atlas();
  a.regions[0].covers.push_back({512, "CB", "Cerebellum"});
  EXPECT_EQ(a.find_region("cb")->id, 1);
}

TEST(RegionIndex, FindsTheIdOrNamesTheMissingOne) {
  const Atlas a = figure4_atlas();
  EXPECT_EQ(a.region_index(1), 1);
  try {
    a.region_index(9);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("has no region with id 9"));
  }
}

TEST(SubdividedAtlas, IsAValidAtlasOfTheFinerLevel) {
  const Atlas a = figure4_atlas();
  for (int k = 1; k <= 3; ++k) {
    const Atlas fine = subdivided_atlas(a, k);
    EXPECT_NO_THROW(validate(fine));
    EXPECT_EQ(fine.level, k);
    EXPECT_EQ(fine.mesh.num_quads(), 3 << (2 * k));
    EXPECT_EQ(fine.mesh.crease_edges.size(), a.mesh.crease_edges.size() << k);
    EXPECT_EQ(fine.mesh.crease_vertices, a.mesh.crease_vertices);
    EXPECT_EQ(fine.mesh.vertices.row(0), a.mesh.vertices.row(0));  // the crease vertex stays
    expect_same(atlas_from_json(to_json(fine)), fine);
  }
}

}  // namespace
}  // namespace geneatlas::atlas
