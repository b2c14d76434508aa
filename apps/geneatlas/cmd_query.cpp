// `query`: which genes of a section show a pattern in a region (paper sec. 4.2-4.3).
#include <chrono>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "geneatlas/query/packed_from_store.h"
#include "geneatlas/query/query.h"
#include "geneatlas/query/query_arguments.h"
#include "geneatlas/query/store_source.h"

namespace geneatlas::cli {
namespace {

struct QueryCommand {
  query::QueryArguments query;
  std::string db, packed;
  bool json = false, store_summaries = false;
};

void run(const QueryCommand& command) {
  const query::QueryArguments& args = command.query;
  const query::Query q = query::make_query(args);

  if (command.store_summaries) {
    store::Database db = store::Database::open(command.db, store::OpenMode::read_write);
    std::cerr << fmt::format("stored query summaries of {} images\n", query::store_query_summaries(db));
  }
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<query::DatabaseStore> store;
  std::unique_ptr<query::PackedFileSource> packed;
  if (command.packed.empty()) {
    store = std::make_unique<query::DatabaseStore>(command.db);
  } else {
    const store::Database db = store::Database::open(command.db, store::OpenMode::read_only);
    packed = query::open_packed_section(db, args.section, command.packed);
  }
  const auto opened = std::chrono::steady_clock::now();
  const query::QueryResult result = packed ? query::run_query(*packed, q) : query::run_query(*store, q);
  const auto done = std::chrono::steady_clock::now();
  const double open_ms = std::chrono::duration<double, std::milli>(opened - start).count();
  const double query_ms = std::chrono::duration<double, std::milli>(done - opened).count();

  if (command.json) {
    nlohmann::json out;
    out["section"] = args.section;
    out["norm"] = args.norm;
    const bool full_scan = args.exhaustive || args.level < query::kFinestLevel;
    out["engine"] = full_scan ? "exhaustive" : "multiresolution";
    out["level"] = args.level;
    auto& results = out["results"] = nlohmann::json::array();
    for (const auto& m : result.matches) results.push_back({{"gene", m.gene}, {"error", m.error}});
    out["time_ms"] = query_ms;
    out["open_ms"] = open_ms;
    out["stats"] = {{"region_quads", result.stats.region_quads},
                    {"genes_at_level", result.stats.genes_at_level},
                    {"finest_bytes_read", result.stats.finest_bytes_read},
                    {"summary_bytes_read", result.stats.summary_bytes_read}};
    std::cout << out.dump(1) << '\n';
    return;
  }
  std::cout << fmt::format("{:>4}  {:<24} {:>12}\n", "rank", "gene", "error");
  for (std::size_t i = 0; i < result.matches.size(); ++i)
    std::cout << fmt::format("{:>4}  {:<24} {:>12.4f}\n", i + 1, result.matches[i].gene, result.matches[i].error);
  const std::string compared = args.level < query::kFinestLevel
                                   ? fmt::format("full scan comparing level-{} quads", args.level)
                                   : fmt::format("{} search", args.exhaustive ? "exhaustive" : "multi-resolution");
  std::cout << fmt::format("{} genes in {:.2f} ms ({} over {} level-5 quads; database opened in {:.0f} ms)\n",
                           result.matches.size(), query_ms, compared, result.stats.region_quads, open_ms);
}

void add_query_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("query", "Rank the genes of a section by how well they match a pattern in a region");
  static QueryCommand command;
  query::QueryArguments& args = command.query;
  cmd->add_option("--db", command.db, "Expression database (geneatlas ingest)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--section", args.section, "Atlas section")->required();
  cmd->add_option("--packed", command.packed, "Search this packed file of the section (geneatlas pack) instead of the database")
      ->check(CLI::ExistingFile);
  cmd->add_option("--region", args.regions, "Region name, acronym or covered structure (repeatable)");
  cmd->add_option("--paint", args.paint,
                  "Painted region: JSON {\"level\": L, \"quads\": [...]} (intersected with --region)");
  cmd->add_option("--target", args.target,
                  "high|medium|low|none, gene:NAME, or paint:FILE with "
                  "{\"level\": L, \"quads\": [[q, \"high\"], ...], \"background\": \"none\"}");
  cmd->add_option("--norm", args.norm, "l1 (average level, eq. 3) or chi2 (per-quad counts)")
      ->check(CLI::IsMember({"l1", "chi2"}));
  cmd->add_option("--top", args.top, "Number of genes to return");
  cmd->add_flag("--exhaustive", args.exhaustive, "Full scan at level 5 instead of the multi-resolution search");
  cmd->add_option("--level", args.level,
                  "Compare level-J quads (0..5; default 5, the paper's): below 5 each quad's cells are summed "
                  "over its part of the region (a full scan)")
      ->check(CLI::Range(0, query::kFinestLevel));
  cmd->add_flag("--json", command.json, "Print {\"results\": [{\"gene\", \"error\"}], ...} as JSON");
  cmd->add_flag("--store-summaries", command.store_summaries,
                "First store the query's band sums in the database (opened read-write), so that it opens "
                "without reading level-5 data");
  cmd->callback([] { run(command); });
}

const CommandRegistrar query_registrar{60, add_query_command};

}  // namespace
}  // namespace geneatlas::cli
