#pragma once
// Per-region expression tables (`geneatlas export`, the Python module's `table`): for each
// gene and section, the cells of each atlas region (and optionally of each level-J quad)
// at each expression level, the region's area in the fitted mesh, the expressing cells per
// mm², the average level (paper eq. 3), and the image the numbers come from. One row per
// (gene, section, region or quad), long format; the columns are docs/formats.md's
// ("Per-region expression table").
//
// The image of a gene at a section is the one the store chooses for queries
// (store::Database::chosen_image), so the table holds what the queries search.
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "geneatlas/store/database.h"

namespace geneatlas::tables {

struct TableOptions {
  std::optional<int> section;      // every section of the database when absent
  std::vector<std::string> genes;  // names or aliases; every gene with an image when empty
  // The level whose quads eq. 3 averages: a row's average level is the mean, over its
  // level-`level` quads, of each quad's average level (a quad without cells counts 0), as
  // `geneatlas query --level` compares them. 0..5.
  int level = store::kFineLevel;
  // Also one row per level-`quads_level` quad (0..5, at most `level`).
  std::optional<int> quads_level;
  store::ImagePolicy policy = store::ImagePolicy::unflagged_only;
};

struct TableRow {
  std::string gene;
  int section = 0;
  int region_id = 0;
  std::string region;       // acronym (its name when it has none)
  std::string region_name;
  int quad_level = -1;      // -1 on a region's row
  std::int64_t quad = -1;   // level-quad_level quad id (quad-tree order); -1 on a region's row
  std::array<std::uint64_t, 4> cells{};  // high, medium, low, none (store::ExpressionLevel order)
  double area_mm2 = 0;      // of the fitted level-5 mesh on the image
  double expressing_per_mm2 = 0;  // (high + medium + low) / area
  double average_level = 0;       // 0 (none) .. 3 (high), see TableOptions::level
  std::int64_t image_id = 0;
  std::string image;        // its path as ingested
  std::string status;       // ok / flagged
  std::optional<double> fit_error;  // fraction of the tissue area
};

// Calls `row` for each row: by section (ascending), gene (by name, ignoring case), then
// the section's regions in region-table order, then (with quads_level) its quads in
// quad-tree order. Throws geneatlas::Error for an unknown section or gene, a gene without
// an image at a requested section, a level outside 0..5, quads_level above level, or a
// stored fit without vertices.
void for_each_row(const store::Database& db, const TableOptions& options,
                  const std::function<void(const TableRow&)>& row);
std::vector<TableRow> region_table(const store::Database& db, const TableOptions& options);

// The column names, in order: the CSV header and the Python module's field names. Each
// names its unit where it has one (docs/formats.md).
const std::vector<std::string>& column_names();

// The CSV header line (without the newline) and one row in that form (RFC 4180 quoting;
// numbers written so that they read back to the same double; empty for absent values).
std::string csv_header();
std::string csv_row(const TableRow& row);

// Writes the header and every row to `out`; returns the number of rows.
std::int64_t write_csv(const store::Database& db, const TableOptions& options, std::ostream& out);

}  // namespace geneatlas::tables
