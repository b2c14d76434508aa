#include "geneatlas/query/packed_from_store.h"

#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"
#include "geneatlas/query/store_source.h"

namespace geneatlas::query {

namespace {

constexpr const char* kRecordFormat = "geneatlas packed section";

std::filesystem::path record_path(const std::filesystem::path& file) { return file.string() + ".json"; }

}  // namespace

PackSummary pack_section(const store::Database& db, int section, const std::filesystem::path& file, bool with_counts,
                         const std::function<void(int, int)>& progress) {
  const atlas::Atlas atlas = db.section_atlas(section);  // throws for an unknown section
  const std::vector<store::ExpressionRef> genes = query_genes(db, section);
  if (genes.empty()) throw Error(fmt::format("{}: section {} has no gene with a usable image", db.file().string(), section));
  std::vector<std::string> names;
  for (const auto& g : genes) names.push_back(g.gene_name);
  const std::int64_t changes = db.section_changes(section);
  std::filesystem::remove(record_path(file));  // no record claims the file while it is written
  PackedFileWriter writer(file, atlas, names, {0, 1, 2}, with_counts);
  for (std::size_t g = 0; g < genes.size(); ++g) {
    writer.write(static_cast<int>(g), image_finest_counts(db, genes[g].image_id));
    if (progress) progress(static_cast<int>(g) + 1, static_cast<int>(genes.size()));
  }
  writer.finish();
  const nlohmann::json record = {{"format", kRecordFormat},
                                 {"database", std::filesystem::absolute(db.file()).string()},
                                 {"section", section},
                                 {"section_changes", changes},
                                 {"genes", genes.size()},
                                 {"with_counts", with_counts}};
  std::ofstream out(record_path(file));
  out << record.dump(1) << '\n';
  if (!out) throw Error(fmt::format("cannot write {}", record_path(file).string()));
  return {static_cast<int>(genes.size()), writer.file_bytes()};
}

std::unique_ptr<PackedFileSource> open_packed_section(const store::Database& db, int section,
                                                      const std::filesystem::path& file) {
  const std::filesystem::path record_file = record_path(file);
  if (!std::filesystem::exists(record_file))
    throw Error(fmt::format("{}: no record {} beside it (make packed files with geneatlas pack)", file.string(),
                            record_file.string()));
  const nlohmann::json record = read_json_file(record_file);
  const auto integer = [&](const char* key) { return record.contains(key) && record[key].is_number_integer(); };
  if (!record.is_object() || !record.contains("format") || record["format"] != kRecordFormat || !integer("section") ||
      !integer("section_changes"))
    throw Error(fmt::format("{}: not the record of a packed section (format \"{}\" with integer section and "
                            "section_changes expected)",
                            record_file.string(), kRecordFormat));
  const int packed_section = record["section"].get<int>();
  if (packed_section != section)
    throw Error(fmt::format("{} holds section {}, not section {}", file.string(), packed_section, section));
  const std::int64_t packed_changes = record["section_changes"].get<std::int64_t>();
  const std::int64_t changes = db.section_changes(section);
  if (packed_changes != changes)
    throw Error(fmt::format("{} is stale: section {} of {} has changed since it was packed ({} changes then, {} now); "
                            "run geneatlas pack again",
                            file.string(), section, db.file().string(), packed_changes, changes));
  return std::make_unique<PackedFileSource>(db.section_atlas(section), file);
}

}  // namespace geneatlas::query
