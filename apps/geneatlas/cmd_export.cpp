// `export`: the per-region expression table of a database as CSV (docs/formats.md).
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "commands.h"
#include "geneatlas/core/error.h"
#include "geneatlas/tables/region_table.h"

namespace geneatlas::cli {
namespace {

void add_export_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("export", "Write per-region (and per-quad) expression tables of a database as CSV");
  static std::string db_file, out_file;
  static tables::TableOptions options;
  static std::optional<int> section, quads_level;
  static bool include_flagged = false;
  cmd->add_option("--db", db_file, "Expression database (geneatlas ingest)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--section", section, "Only this atlas section (default: every section)");
  cmd->add_option("--genes", options.genes, "Only these genes (names or aliases; default: every gene)");
  cmd->add_option("--level", options.level,
                  "Average level over level-J quads (0..5; default 5, as the query's --level)")
      ->check(CLI::Range(0, 5));
  cmd->add_option("--quads", quads_level, "Also one row per level-J quad (0..5, at most --level), with its region")
      ->check(CLI::Range(0, 5));
  cmd->add_flag("--include-flagged", include_flagged,
                "Also use flagged images where a gene has no unflagged one (as the queries do not)");
  cmd->add_option("--out", out_file, "CSV file to write")->required();
  cmd->callback([] {
    options.section = section;
    options.quads_level = quads_level;
    options.policy = include_flagged ? store::ImagePolicy::allow_flagged : store::ImagePolicy::unflagged_only;
    const store::Database db = store::Database::open(db_file, store::OpenMode::read_only);
    std::ofstream out(out_file);
    if (!out) throw Error(fmt::format("{}: cannot write the table", out_file));
    const std::int64_t rows = tables::write_csv(db, options, out);
    out.close();
    if (!out) throw Error(fmt::format("{}: cannot write the table", out_file));
    std::cerr << fmt::format("wrote {} rows to {}\n", rows, out_file);
  });
}

const CommandRegistrar export_registrar{62, add_export_command};

}  // namespace
}  // namespace geneatlas::cli
