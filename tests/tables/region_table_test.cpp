// The per-region table on the small demo database (CTest fixture demo_database), against
// independent computations: counts summed from the stored level-5 counts, fitted areas
// from point location of a pixel grid in the fitted mesh, average levels from the query
// engine's L1 error against the level `none`, and per-quad rows that add up to their
// region's.
#include "geneatlas/tables/region_table.h"

#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include <gtest/gtest.h>

#include "geneatlas/core/error.h"
#include "geneatlas/query/query.h"
#include "geneatlas/query/store_source.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "geneatlas/subdiv/locate.h"

namespace geneatlas::tables {
namespace {

namespace fs = std::filesystem;

class RegionTableTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(GENEATLAS_DEMO_DB)) GTEST_SKIP() << GENEATLAS_DEMO_DB << " is missing (CTest fixture demo_database)";
    db_ = std::make_unique<store::Database>(store::Database::open(GENEATLAS_DEMO_DB, store::OpenMode::read_only));
  }
  std::unique_ptr<store::Database> db_;
};

constexpr int kSection = 6;

TEST_F(RegionTableTest, RegionCountsAreTheStoredLevel5CountsSummedPerRegion) {
  TableOptions options;
  options.section = kSection;
  const std::vector<TableRow> rows = region_table(*db_, options);
  const atlas::Atlas atlas = db_->section_atlas(kSection);
  const auto refs = db_->expressions(kSection);
  ASSERT_FALSE(refs.empty());
  std::size_t checked = 0;
  for (const store::ExpressionRef& ref : refs) {
    const store::CountGrid fine = db_->image_counts(ref.image_id, 5);
    std::map<int, std::array<std::uint64_t, 4>> truth;
    for (std::size_t q = 0; q < fine.quads.size(); ++q)
      for (int l = 0; l < 4; ++l) truth[atlas.mesh.quad_regions[q >> 10]][l] += fine.quads[q][l];
    for (const TableRow& row : rows) {
      if (row.gene != ref.gene_name) continue;
      EXPECT_EQ(row.image_id, ref.image_id);
      EXPECT_EQ(row.cells, truth.at(row.region_id)) << row.gene << " " << row.region;
      EXPECT_EQ(row.status, "ok");
      ASSERT_TRUE(row.fit_error.has_value());
      EXPECT_EQ(*row.fit_error, *ref.fit_error);
      ++checked;
    }
  }
  const std::set<int> regions(atlas.mesh.quad_regions.begin(), atlas.mesh.quad_regions.end());
  EXPECT_EQ(checked, refs.size() * regions.size());
}

TEST_F(RegionTableTest, FittedAreasAgreeWithPointLocationOfPixels) {
  const store::ExpressionRef ref = db_->expressions(kSection).front();
  TableOptions options;
  options.section = kSection;
  options.genes = {ref.gene_name};
  const std::vector<TableRow> rows = region_table(*db_, options);

  const store::ImageRecord image = db_->image(ref.image_id);
  const atlas::Atlas atlas = db_->section_atlas(kSection);
  const subdiv::Hierarchy hierarchy(atlas.mesh, 5);
  Positions vertices(atlas.mesh.num_vertices(), 2);
  for (int v = 0; v < vertices.rows(); ++v)
    for (int c = 0; c < 2; ++c) vertices(v, c) = image.fit["vertices"][v][c].get<double>();
  const subdiv::QuadLocator locator(hierarchy.level(5), hierarchy.positions(vertices, 5));
  // Samples every `step` pixels, each standing for step² px².
  const int step = 2;
  std::map<int, double> samples;
  for (int y = 0; y < image.height; y += step)
    for (int x = 0; x < image.width; x += step) {
      const int quad = locator.locate(Vec2(x + 0.5, y + 0.5));
      if (quad >= 0) samples[atlas.mesh.quad_regions[quad >> 10]] += 1;
    }
  const double mm2_per_sample = step * step * image.pixel_size_um * image.pixel_size_um * 1e-6;
  ASSERT_EQ(rows.size(), samples.size());
  for (const TableRow& row : rows) {
    const double sampled = samples.at(row.region_id) * mm2_per_sample;
    EXPECT_NEAR(row.area_mm2, sampled, 0.02 * sampled + 0.002) << row.region;
    EXPECT_GT(row.area_mm2, 0) << row.region;
    EXPECT_DOUBLE_EQ(row.expressing_per_mm2, (row.cells[0] + row.cells[1] + row.cells[2]) / row.area_mm2);
  }
}

TEST_F(RegionTableTest, AverageLevelIsTheQueryEnginesL1ErrorAgainstNonePerQuad) {
  const query::DatabaseStore store(GENEATLAS_DEMO_DB);
  const atlas::Atlas atlas = db_->section_atlas(kSection);
  for (const int level : {3, 5}) {
    TableOptions options;
    options.section = kSection;
    options.level = level;
    const std::vector<TableRow> rows = region_table(*db_, options);
    for (const std::string region : {"TH", "Isocortex"}) {
      query::Query q;
      q.section = kSection;
      q.regions = {region};
      q.target = query::UniformTarget{query::Level::none};
      q.level = level;
      q.top_k = 100;
      const query::QueryResult result = query::run_query(store, q);
      const double quads = static_cast<double>(result.stats.region_quads >> (2 * (5 - level)));
      ASSERT_FALSE(result.matches.empty());
      for (const query::Match& m : result.matches) {
        const auto row = std::find_if(rows.begin(), rows.end(),
                                      [&](const TableRow& r) { return r.gene == m.gene && r.region == region; });
        ASSERT_NE(row, rows.end()) << m.gene;
        // The engine's codes round each quad's average to 1/85 level.
        EXPECT_NEAR(row->average_level, m.error / quads, 1.0 / 170) << m.gene << " " << region << " level " << level;
      }
    }
  }
}

TEST_F(RegionTableTest, QuadRowsAddUpToTheirRegionsRows) {
  const store::ExpressionRef ref = db_->expressions(kSection).front();
  TableOptions options;
  options.section = kSection;
  options.genes = {ref.gene_name};
  options.level = 4;
  options.quads_level = 2;
  const std::vector<TableRow> rows = region_table(*db_, options);
  const atlas::Atlas atlas = db_->section_atlas(kSection);
  std::map<int, TableRow> regions, sums;
  std::int64_t quads = 0;
  for (const TableRow& r : rows) {
    if (r.quad_level < 0) {
      regions[r.region_id] = r;
      continue;
    }
    EXPECT_EQ(r.quad_level, 2);
    EXPECT_EQ(r.quad, quads++);
    EXPECT_EQ(r.region_id, atlas.mesh.quad_regions[r.quad >> 4]);
    TableRow& s = sums[r.region_id];
    for (int l = 0; l < 4; ++l) s.cells[l] += r.cells[l];
    s.area_mm2 += r.area_mm2;
    s.average_level += r.average_level;  // each the mean over its 16 level-4 quads
  }
  EXPECT_EQ(quads, atlas.mesh.num_quads() * 16);
  ASSERT_EQ(sums.size(), regions.size());
  for (const auto& [id, region] : regions) {
    const auto level2_quads = 16 * std::count(atlas.mesh.quad_regions.begin(), atlas.mesh.quad_regions.end(), id);
    EXPECT_EQ(sums[id].cells, region.cells);
    EXPECT_NEAR(sums[id].area_mm2, region.area_mm2, 1e-9 * region.area_mm2);
    EXPECT_NEAR(sums[id].average_level / static_cast<double>(level2_quads), region.average_level, 1e-12);
  }
}

TEST_F(RegionTableTest, FlaggedImagesAreUsedOnlyWhenAskedFor) {
  std::set<std::string> flagged;  // genes whose only image at the section is flagged
  for (const store::ImageRecord& image : db_->images({}, kSection))
    if (image.status == store::ImageStatus::flagged && !db_->chosen_image(db_->find_gene(image.gene)->id, kSection))
      flagged.insert(image.gene);
  ASSERT_FALSE(flagged.empty()) << "the small demo has an image flagged by its fit";
  TableOptions options;
  options.section = kSection;
  for (const TableRow& row : region_table(*db_, options)) EXPECT_FALSE(flagged.contains(row.gene)) << row.gene;
  options.policy = store::ImagePolicy::allow_flagged;
  std::set<std::string> seen;
  for (const TableRow& row : region_table(*db_, options))
    if (flagged.contains(row.gene)) {
      EXPECT_EQ(row.status, "flagged");
      EXPECT_EQ(db_->image(row.image_id).status, store::ImageStatus::flagged);
      seen.insert(row.gene);
    }
  EXPECT_EQ(seen, flagged);
}

TEST_F(RegionTableTest, CsvHasOneHeaderAndOneLinePerRowWithQuotedText) {
  TableOptions options;
  options.section = kSection;
  std::ostringstream out;
  const std::int64_t rows = write_csv(*db_, options, out);
  std::istringstream in(out.str());
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, csv_header());
  EXPECT_EQ(line.substr(0, 20), "gene,section,region_");
  std::int64_t lines = 0;
  while (std::getline(in, line)) ++lines;
  EXPECT_EQ(lines, rows);
  TableRow row;
  row.gene = "Gad1";
  row.region = "CUL4, 5";
  row.region_name = "a \"quoted\" name";
  row.image = "x.png";
  row.status = "ok";
  const std::string text = csv_row(row);
  EXPECT_NE(text.find(",\"CUL4, 5\",\"a \"\"quoted\"\" name\",,,"), std::string::npos) << text;
  EXPECT_EQ(text.substr(text.size() - 4), ",ok,") << text;  // no fit error: empty
}

TEST_F(RegionTableTest, BadOptionsAreRefusedNamingWhatWasWrong) {
  auto message = [&](const TableOptions& options) {
    try {
      region_table(*db_, options);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  TableOptions options;
  options.genes = {"nosuchgene"};
  EXPECT_NE(message(options).find("no gene 'nosuchgene'"), std::string::npos) << message(options);
  options = {};
  options.section = 99;
  EXPECT_NE(message(options).find("99"), std::string::npos) << message(options);
  options = {};
  options.level = 6;
  EXPECT_NE(message(options).find("level 6 is out of range"), std::string::npos) << message(options);
  options = {};
  options.level = 2;
  options.quads_level = 3;
  EXPECT_NE(message(options).find("quad level 3 is out of range 0..2"), std::string::npos) << message(options);
  options = {};
  options.section = 5;  // the small demo has no genes there
  options.genes = {db_->expressions(kSection).front().gene_name};
  EXPECT_NE(message(options).find("has no usable image at section 5"), std::string::npos) << message(options);
}

}  // namespace
}  // namespace geneatlas::tables
