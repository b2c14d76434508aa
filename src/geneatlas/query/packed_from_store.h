#pragma once
// Packed files (packed_file.h) made from an expression database, for sections too large to
// query from SQLite at interactive speed, and the record that says which database state a
// packed file holds (docs/query.md, "Packing a database").
//
// Beside FILE, FILE.json records {"format": "geneatlas packed section", "database",
// "section", "section_changes", "genes", "with_counts"}; section_changes is the database's
// change counter of the section (store::Database::section_changes) when it was packed, so a
// later save or ingest makes the file stale, and reading it then is refused.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>

#include "geneatlas/query/packed_file.h"
#include "geneatlas/store/database.h"

namespace geneatlas::query {

struct PackSummary {
  int genes = 0;
  std::uint64_t file_bytes = 0;
};

// Writes section `section` of `db`: per gene the image a query uses (store/database.h), its
// level-5 data, band sums at levels 0, 1, 2 and, with `with_counts`, the counts (chi-squared
// and coarser-level comparisons need them; 8 more bytes per level-5 quad). `progress(done,
// total)` is called after each gene when given. Throws geneatlas::Error for an unknown
// section, a section without genes, or a file that cannot be written.
PackSummary pack_section(const store::Database& db, int section, const std::filesystem::path& file, bool with_counts,
                         const std::function<void(int, int)>& progress = {});

// Opens a packed file of `db`'s section `section`, refusing (geneatlas::Error naming both)
// a file without its record, of another section, or packed before the section's last change.
std::unique_ptr<PackedFileSource> open_packed_section(const store::Database& db, int section,
                                                      const std::filesystem::path& file);

}  // namespace geneatlas::query
