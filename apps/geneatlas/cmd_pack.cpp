// `pack`: a section of an expression database as a packed, memory-mapped file that
// `geneatlas query --packed` searches at the speed docs/query.md measures.
#include <cstdio>
#include <iostream>
#include <string>

#include <fmt/format.h>

#include "commands.h"
#include "geneatlas/query/packed_from_store.h"

namespace geneatlas::cli {
namespace {

void add_pack_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("pack", "Write a section of a database as a packed file for fast queries");
  static std::string db_file, out_file;
  static int section = 0;
  static bool with_counts = false;
  cmd->add_option("--db", db_file, "Expression database (geneatlas ingest)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--section", section, "Atlas section")->required();
  cmd->add_option("--out", out_file, "Packed file to write (and OUT.json, the database state it holds)")->required();
  cmd->add_flag("--counts", with_counts,
                "Also store the cell counts (8 bytes per level-5 quad and gene), for chi2 and --level queries");
  cmd->callback([] {
    const store::Database db = store::Database::open(db_file, store::OpenMode::read_only);
    const query::PackSummary summary = query::pack_section(db, section, out_file, with_counts, [](int done, int total) {
      if (done % 500 == 0 || done == total) std::cerr << fmt::format("packed {} / {} genes\n", done, total);
    });
    std::cout << fmt::format("{}: section {}, {} genes, {:.1f} MB{}\n", out_file, section, summary.genes,
                             summary.file_bytes / 1e6, with_counts ? ", with counts" : "");
  });
}

const CommandRegistrar pack_registrar{65, add_pack_command};

}  // namespace
}  // namespace geneatlas::cli
