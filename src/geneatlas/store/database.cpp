#include "geneatlas/store/database.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <unordered_map>
#include <unordered_set>

#include <fmt/format.h>
#include <sqlite3.h>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/text.h"
#include "geneatlas/store/encoding.h"
#include "geneatlas/store/hash.h"
#include "geneatlas/store/schema.h"
#include "geneatlas/store/sqlite.h"

namespace geneatlas::store {

namespace {

constexpr int kBusyTimeoutMs = 30000;
constexpr char kSqliteMagic[16] = "SQLite format 3";  // 15 characters and a NUL, as in the file

// Refuses, before SQLite touches it, a file that is not an SQLite database at all.
void check_sqlite_header(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec) || std::filesystem::file_size(file, ec) == 0) return;
  std::ifstream in(file, std::ios::binary);
  char header[16] = {};
  in.read(header, sizeof header);
  if (!in || std::memcmp(header, kSqliteMagic, sizeof header) != 0)
    throw Error(fmt::format("{}: not a geneatlas database (not an SQLite file); left unchanged", file.string()));
}

std::string json_text(const nlohmann::json& j) { return j.dump(); }

nlohmann::json parse_json_column(const std::string& text, const std::string& what) {
  if (text.empty()) return nullptr;
  return parse_json(text, fmt::format("database column {}", what));
}

// Eligibility and order of the images that may stand for a gene at a section (?1 = 1 when
// flagged images are allowed): a person's choice first, then unflagged, then the best fit.
constexpr const char* kEligible =
    "i.status != 'failed' AND (i.preferred = 1 OR i.status = 'ok' OR ?1 = 1)";
constexpr const char* kChoiceOrder =
    "i.preferred DESC, i.status = 'flagged', i.fit_error IS NULL, i.fit_error, i.id";

// The columns read_image_row reads. A file older than version 3 opened read-only has no
// pixel sizes: its images were all analysed at the default.
std::string image_columns(int schema_version) {
  return fmt::format(
      "i.id, i.path, i.sha256, g.name, i.section, i.status, i.flags_json, i.fit_json, i.fit_error, i.error, "
      "i.timings_json, i.width, i.height, i.preferred, i.ingested_at, {}",
      schema_version >= 3 ? "i.pixel_size_um" : fmt::format("{}", image::kDefaultPixelSizeUm));
}

ImageRecord read_image_row(const sql::Statement& s) {
  ImageRecord r;
  r.id = s.int64(0);
  r.path = s.text(1);
  r.sha256 = s.text(2);
  r.gene = s.text(3);
  if (!s.is_null(4)) r.section = s.int32(4);
  r.status = parse_status(s.text(5));
  for (const auto& flag : parse_json_column(s.text(6), "images.flags_json")) r.flags.push_back(flag.get<std::string>());
  r.fit = s.is_null(7) ? nlohmann::json() : parse_json_column(s.text(7), "images.fit_json");
  if (!s.is_null(8)) r.fit_error = s.real(8);
  r.error = s.text(9);
  r.timings = parse_json_column(s.text(10), "images.timings_json");
  r.width = s.int32(11);
  r.height = s.int32(12);
  r.preferred = s.int64(13) != 0;
  r.ingested_at = s.text(14);
  r.pixel_size_um = s.real(15);
  return r;
}

}  // namespace

const char* status_name(ImageStatus status) {
  switch (status) {
    case ImageStatus::ok: return "ok";
    case ImageStatus::flagged: return "flagged";
    case ImageStatus::failed: return "failed";
  }
  return "?";
}

ImageStatus parse_status(std::string_view name) {
  if (name == "ok") return ImageStatus::ok;
  if (name == "flagged") return ImageStatus::flagged;
  if (name == "failed") return ImageStatus::failed;
  throw Error(fmt::format("unknown image status '{}' (ok, flagged, failed)", name));
}

struct Database::Impl {
  std::filesystem::path file;
  bool read_only = false;
  int schema_version = kSchemaVersion;  // lower only for an older file opened read-only
  sql::Connection connection;
  std::unordered_map<std::string, std::unique_ptr<sql::Statement>> statements;

  Impl(const std::filesystem::path& f, bool ro)
      : file(f),
        read_only(ro),
        connection(f.string(), ro ? SQLITE_OPEN_READONLY : (SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE)) {}

  // A cached prepared statement, reset (and so its read snapshot released) when the
  // returned handle goes out of scope: a statement left mid-result would pin the reader
  // to an old snapshot and keep the WAL from being checkpointed.
  struct ResetStatement {
    void operator()(sql::Statement* s) const { s->reset(); }
  };
  using StatementUse = std::unique_ptr<sql::Statement, ResetStatement>;
  StatementUse prepare(const std::string& text) {
    auto& slot = statements[text];
    if (!slot) slot = std::make_unique<sql::Statement>(connection, text);
    return StatementUse(slot.get());
  }

  void require_writable(const char* what) const {
    if (read_only) throw Error(fmt::format("{}: opened read-only, cannot {}", file.string(), what));
  }

  void initialise() {
    connection.exec("PRAGMA journal_mode = WAL");
    sql::Transaction t(connection);
    connection.exec(kSchemaSql);
    connection.exec(fmt::format("PRAGMA application_id = {}", kApplicationId));
    connection.exec(fmt::format("PRAGMA user_version = {}", kSchemaVersion));
    prepare("INSERT INTO meta(key, value) VALUES ('created_by', 'geneatlas 0.1.0')")->run();
    prepare("INSERT INTO meta(key, value) VALUES ('created_at', strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))")->run();
    t.commit();
  }

  void check_identity() {
    const auto app_id = static_cast<std::int32_t>(connection.query_int("PRAGMA application_id"));
    const auto version = connection.query_int("PRAGMA user_version");
    const auto objects = connection.query_int("SELECT count(*) FROM sqlite_master");
    if (app_id == 0 && version == 0 && objects == 0) {
      if (read_only) throw Error(fmt::format("{}: empty file, not a geneatlas database", file.string()));
      initialise();
      return;
    }
    if (app_id != kApplicationId)
      throw Error(fmt::format("{}: an SQLite database but not a geneatlas one (application_id {:#x}, expected {:#x}); "
                              "left unchanged",
                              file.string(), static_cast<std::uint32_t>(app_id), kApplicationId));
    if (version > kSchemaVersion)
      throw Error(fmt::format("{}: made by a newer geneatlas (schema version {}; this build reads version {}); "
                              "left unchanged, use a newer geneatlas",
                              file.string(), version, kSchemaVersion));
    if (version < kOldestSchemaVersion)
      throw Error(fmt::format("{}: schema version {} is older than any this build reads ({} to {})", file.string(),
                              version, kOldestSchemaVersion, kSchemaVersion));
    if (!read_only) connection.exec("PRAGMA journal_mode = WAL");
    schema_version = static_cast<int>(version);
    if (schema_version < kSchemaVersion && !read_only) upgrade();
  }

  // Brings an older file to kSchemaVersion in one transaction (docs/store.md, "Identity and
  // versions"). Another writer may have done it meanwhile: the version is read again under
  // the write lock.
  void upgrade() {
    sql::Transaction t(connection);
    schema_version = static_cast<int>(connection.query_int("PRAGMA user_version"));
    if (schema_version < 2) connection.exec("ALTER TABLE sections ADD COLUMN changes INTEGER NOT NULL DEFAULT 0");
    if (schema_version < 3)
      connection.exec(fmt::format("ALTER TABLE images ADD COLUMN pixel_size_um REAL NOT NULL DEFAULT {} "
                                  "CHECK (pixel_size_um > 0)",
                                  image::kDefaultPixelSizeUm));
    connection.exec(fmt::format("PRAGMA user_version = {}", kSchemaVersion));
    t.commit();
    schema_version = kSchemaVersion;
  }

  // In the transaction of every write that changes what the section's queries read.
  void count_section_change(int section) {
    prepare("UPDATE sections SET changes = changes + 1 WHERE number = ?1")->bind(1, section).run();
  }

  std::int64_t gene_id(std::string_view name) {
    auto insert = prepare("INSERT OR IGNORE INTO genes(name) VALUES (?1)");
    insert->bind(1, name).run();
    auto select = prepare("SELECT id FROM genes WHERE name = ?1");
    select->bind(1, name);
    GENEATLAS_ASSERT(select->step(), "gene just inserted is missing");
    return select->int64(0);
  }

  void insert_counts(std::int64_t image_id, const CountGrid& fine) {
    auto insert = prepare("INSERT INTO counts(image_id, level, total_cells, data) VALUES (?1, ?2, ?3, ?4)");
    for (int level = fine.level; level >= 0; --level) {
      const CountGrid grid = coarsen(fine, level);
      std::uint64_t cells = 0;
      for (const CellCounts& c : grid.quads) cells += total(c);
      insert->bind(1, image_id).bind(2, level).bind(3, static_cast<std::int64_t>(cells));
      insert->bind_blob(4, encode_counts(grid)).run();
    }
  }

  void insert_counts(std::int64_t image_id, const EncodedCounts& encoded) {
    auto insert = prepare("INSERT INTO counts(image_id, level, total_cells, data) VALUES (?1, ?2, ?3, ?4)");
    for (int level = encoded.fine_level; level >= 0; --level) {
      insert->bind(1, image_id).bind(2, level).bind(3, static_cast<std::int64_t>(encoded.total_cells));
      insert->bind_blob(4, encoded.levels[level]).run();
    }
  }

  void check_counts(const ImageEntry& e, const SectionInfo& section) const {
    if (e.encoded_counts) return check_encoded_counts(e, section);
    if (!e.counts) throw Error(fmt::format("{}: image with status {} has no counts", e.path, status_name(e.status)));
    if (e.counts->level != section.fine_level || e.counts->num_quads() != section.num_fine_quads())
      throw Error(fmt::format("{}: counts of level {} with {} quads do not match section {} (level {}, {} quads)",
                              e.path, e.counts->level, e.counts->num_quads(), section.number, section.fine_level,
                              section.num_fine_quads()));
  }

  // Encoded counts must be the section's grid at every level: checked from each blob's
  // header (its level and quad count), without inflating it.
  void check_encoded_counts(const ImageEntry& e, const SectionInfo& section) const {
    const EncodedCounts& c = *e.encoded_counts;
    if (e.counts) throw Error(fmt::format("{}: counts given both plain and encoded", e.path));
    if (c.fine_level != section.fine_level || c.levels.size() != static_cast<std::size_t>(c.fine_level) + 1)
      throw Error(fmt::format("{}: encoded counts of level {} ({} levels) do not match section {} (level {})", e.path,
                              c.fine_level, c.levels.size(), section.number, section.fine_level));
    for (int level = 0; level <= c.fine_level; ++level) {
      const std::vector<std::uint8_t>& blob = c.levels[level];
      const auto read = [&](std::size_t offset, std::span<std::uint8_t> out) {
        if (offset + out.size() > blob.size()) throw Error(fmt::format("{}: encoded counts are truncated", e.path));
        std::memcpy(out.data(), blob.data() + offset, out.size());
      };
      const EncodedLayout layout = read_layout(read, blob.size(), fmt::format("{} level {}", e.path, level));
      const std::size_t quads = static_cast<std::size_t>(section.num_level0_quads) << (2 * level);
      if (layout.level != level || layout.num_quads != quads)
        throw Error(fmt::format("{}: encoded level {} holds level {} with {} quads, section {} has {}", e.path, level,
                                layout.level, layout.num_quads, section.number, quads));
    }
  }

  // Genes of a statement returning (id, name), with their aliases.
  std::vector<GeneInfo> collect_genes(sql::Statement& s) {
    std::vector<GeneInfo> out;
    while (s.step()) out.push_back({GeneId(s.int32(0)), s.text(1), {}});
    auto aliases = prepare("SELECT alias FROM gene_aliases WHERE gene_id = ?1 ORDER BY alias");
    for (GeneInfo& g : out) {
      aliases->bind(1, g.id.value);
      while (aliases->step()) g.aliases.push_back(aliases->text(0));
      aliases->reset();
    }
    return out;
  }

  // Row id, blob size and level of an image's stored counts at a level.
  struct CountsRow {
    std::int64_t row = 0;
    std::size_t size = 0;
  };
  CountsRow counts_row(std::int64_t image_id, int level) {
    auto s = prepare("SELECT id, length(data) FROM counts WHERE image_id = ?1 AND level = ?2");
    s->bind(1, image_id).bind(2, level);
    if (!s->step()) throw Error(fmt::format("{}: image {} has no counts at level {}", file.string(), image_id, level));
    return {s->int64(0), static_cast<std::size_t>(s->int64(1))};
  }
};

Database::Database(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Database::~Database() = default;
Database::Database(Database&&) noexcept = default;
Database& Database::operator=(Database&&) noexcept = default;

Database Database::open(const std::filesystem::path& file, OpenMode mode) {
  const bool ro = mode == OpenMode::read_only;
  std::error_code ec;
  if (ro && !std::filesystem::exists(file, ec)) throw Error(fmt::format("{}: no such database", file.string()));
  check_sqlite_header(file);
  auto impl = std::make_unique<Impl>(file, ro);
  impl->connection.exec(fmt::format("PRAGMA busy_timeout = {}", kBusyTimeoutMs));
  impl->check_identity();
  impl->connection.exec("PRAGMA foreign_keys = ON");
  // WAL with synchronous = NORMAL: a crash or kill of the process loses no committed
  // transaction and never corrupts the file (a power cut may lose the last few).
  if (!ro) impl->connection.exec("PRAGMA synchronous = NORMAL");
  return Database(std::move(impl));
}

const std::filesystem::path& Database::file() const { return impl_->file; }
bool Database::read_only() const { return impl_->read_only; }

// --- sections

void Database::add_section(const atlas::Atlas& section, int fine_level) {
  impl_->require_writable("add a section");
  atlas::validate(section);
  if (section.level != 0) throw Error(fmt::format("atlas '{}': a section needs a level-0 mesh, not level {}", section.name, section.level));
  const std::string json = atlas::to_json(section).dump();
  const std::string hash = sha256_hex(std::span(reinterpret_cast<const std::uint8_t*>(json.data()), json.size()));
  auto existing = impl_->prepare("SELECT atlas_sha256 FROM sections WHERE number = ?1");
  existing->bind(1, section.section);
  if (existing->step()) {
    if (existing->text(0) == hash) return;
    throw Error(fmt::format("{}: section {} is stored with a different atlas than '{}'; use a new database",
                            impl_->file.string(), section.section, section.name));
  }
  sql::Transaction t(impl_->connection);
  impl_->prepare("INSERT INTO sections(number, name, atlas_json, atlas_sha256, num_level0_quads, fine_level) "
                 "VALUES (?1, ?2, ?3, ?4, ?5, ?6)")
      ->bind(1, section.section).bind(2, section.name).bind(3, json).bind(4, hash)
      .bind(5, section.mesh.num_quads()).bind(6, fine_level).run();
  auto region = impl_->prepare(
      "INSERT INTO regions(section, region_id, name, acronym, color, ontology_id, covers_json, num_quads) "
      "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)");
  for (const atlas::Region& r : section.regions) {
    nlohmann::json covers = nlohmann::json::array();
    for (const auto& c : r.covers) covers.push_back({{"id", c.id}, {"acronym", c.acronym}, {"name", c.name}});
    const auto quads = std::count(section.mesh.quad_regions.begin(), section.mesh.quad_regions.end(), r.id);
    region->bind(1, section.section).bind(2, r.id).bind(3, r.name).bind(4, r.acronym).bind(5, r.color);
    region->bind(6, r.ontology_id).bind(7, json_text(covers)).bind(8, static_cast<std::int64_t>(quads)).run();
  }
  t.commit();
}

std::vector<SectionInfo> Database::sections() const {
  auto s = impl_->prepare(
      "SELECT s.number, s.name, s.num_level0_quads, s.fine_level, "
      "(SELECT count(*) FROM regions r WHERE r.section = s.number) FROM sections s ORDER BY s.number");
  std::vector<SectionInfo> out;
  while (s->step()) out.push_back({s->int32(0), s->text(1), s->int32(2), s->int32(4), s->int32(3)});
  return out;
}

bool Database::has_section(int number) const {
  auto s = impl_->prepare("SELECT 1 FROM sections WHERE number = ?1");
  s->bind(1, number);
  return s->step();
}

SectionInfo Database::section(int number) const {
  for (const SectionInfo& info : sections())
    if (info.number == number) return info;
  std::string known;
  for (const SectionInfo& info : sections()) known += (known.empty() ? "" : ", ") + std::to_string(info.number);
  throw Error(fmt::format("{}: no section {} (sections: {})", impl_->file.string(), number,
                          known.empty() ? "none" : known));
}

atlas::Atlas Database::section_atlas(int number) const {
  section(number);
  auto s = impl_->prepare("SELECT atlas_json FROM sections WHERE number = ?1");
  s->bind(1, number);
  GENEATLAS_ASSERT(s->step(), "section vanished");
  return atlas::atlas_from_json(parse_json_column(s->text(0), "sections.atlas_json"),
                                fmt::format("{} section {}", impl_->file.string(), number));
}

std::int64_t Database::section_changes(int number) const {
  if (impl_->schema_version < 2) {
    // A version-1 file opened read-only: no counter until a writer upgrades the file.
    impl_->schema_version = static_cast<int>(impl_->connection.query_int("PRAGMA user_version"));
    if (impl_->schema_version < 2) {
      section(number);  // throws for an unknown section
      return 0;
    }
  }
  {
    auto s = impl_->prepare("SELECT changes FROM sections WHERE number = ?1");
    s->bind(1, number);
    if (s->step()) return s->int64(0);
  }
  section(number);  // throws, naming the known sections
  GENEATLAS_ASSERT(false, "section lost between two reads");
}

std::vector<atlas::Region> Database::regions(int section_number) const {
  section(section_number);
  auto s = impl_->prepare(
      "SELECT region_id, name, acronym, color, ontology_id, covers_json FROM regions WHERE section = ?1 "
      "ORDER BY region_id");
  s->bind(1, section_number);
  std::vector<atlas::Region> out;
  while (s->step()) {
    atlas::Region r;
    r.id = s->int32(0);
    r.name = s->text(1);
    r.acronym = s->text(2);
    r.color = s->text(3);
    if (!s->is_null(4)) r.ontology_id = s->int64(4);
    for (const auto& c : parse_json_column(s->text(5), "regions.covers_json"))
      r.covers.push_back({c.at("id").get<std::int64_t>(), c.at("acronym").get<std::string>(),
                          c.at("name").get<std::string>()});
    out.push_back(std::move(r));
  }
  return out;
}

// --- genes

GeneId Database::add_gene(std::string_view name) {
  impl_->require_writable("add a gene");
  if (name.empty()) throw Error("gene name is empty");
  return GeneId(static_cast<std::int32_t>(impl_->gene_id(name)));
}

void Database::add_gene_alias(GeneId gene, std::string_view alias) {
  impl_->require_writable("add a gene alias");
  impl_->prepare("INSERT OR IGNORE INTO gene_aliases(gene_id, alias) VALUES (?1, ?2)")->bind(1, gene.value).bind(2, alias).run();
}


std::vector<GeneInfo> Database::genes() const {
  return impl_->collect_genes(*impl_->prepare("SELECT id, name FROM genes ORDER BY name"));
}

std::optional<GeneInfo> Database::find_gene(std::string_view name_or_alias) const {
  auto s = impl_->prepare(
      "SELECT id, name FROM genes WHERE name = ?1 UNION "
      "SELECT g.id, g.name FROM gene_aliases a JOIN genes g ON g.id = a.gene_id WHERE a.alias = ?1 "
      "ORDER BY 2 LIMIT 1");
  s->bind(1, name_or_alias);
  auto found = impl_->collect_genes(*s);
  if (found.empty()) return std::nullopt;
  return found.front();
}

std::vector<GeneInfo> Database::genes_with_prefix(std::string_view prefix, int limit, GeneListing listing) const {
  // LIKE is case-insensitive for ASCII; escape its wildcards in the prefix.
  std::string pattern;
  for (char c : prefix) {
    if (c == '%' || c == '_' || c == '\\') pattern += '\\';
    pattern += c;
  }
  pattern += '%';
  auto s = impl_->prepare(
      "SELECT id, name FROM genes WHERE name LIKE ?1 ESCAPE '\\' AND (?3 = 0 OR EXISTS "
      "(SELECT 1 FROM images i WHERE i.gene_id = genes.id AND i.status != 'failed')) ORDER BY name LIMIT ?2");
  s->bind(1, pattern).bind(2, limit).bind(3, listing == GeneListing::with_counted_images ? 1 : 0);
  return impl_->collect_genes(*s);
}

// --- images

std::int64_t Database::add_image(const ImageEntry& e) { return add_images({&e, 1}).front(); }

std::vector<std::int64_t> Database::add_images(std::span<const ImageEntry> entries) {
  impl_->require_writable("add an image");
  std::unordered_set<std::string_view> hashes;
  for (const ImageEntry& e : entries) {
    if (e.sha256.empty()) throw Error(fmt::format("{}: image without a content hash", e.path));
    if (image_with_hash(e.sha256))
      throw Error(fmt::format("{}: an image with the same content is already stored", e.path));
    if (!hashes.insert(e.sha256).second)
      throw Error(fmt::format("{}: an image with the same content comes earlier in the batch", e.path));
    if (!is_valid_utf8(e.gene)) throw Error(fmt::format("{}: the gene name is not valid UTF-8 text", e.path));
    if (!(e.pixel_size_um > 0) || !std::isfinite(e.pixel_size_um))
      throw Error(fmt::format("{}: pixel size {} µm is not a positive number", e.path, e.pixel_size_um));
    std::optional<SectionInfo> info;
    if (e.section) info = section(*e.section);
    for (const DerivedSummary& summary : e.summaries)
      if (summary.kind.empty()) throw Error(fmt::format("{}: a summary without a kind name", e.path));
    if (e.status == ImageStatus::failed) {
      if (e.counts || e.encoded_counts || !e.summaries.empty())
        throw Error(fmt::format("{}: a failed image cannot have counts or summaries", e.path));
    } else {
      if (!info) throw Error(fmt::format("{}: a counted image needs a section", e.path));
      impl_->check_counts(e, *info);
    }
  }
  std::vector<std::int64_t> ids;
  sql::Transaction t(impl_->connection);
  for (const ImageEntry& e : entries) {
    nlohmann::json flags = e.flags;
    const std::int64_t gene = impl_->gene_id(e.gene.empty() ? std::string_view("unknown") : std::string_view(e.gene));
    impl_->prepare("INSERT INTO images(path, sha256, gene_id, section, status, flags_json, fit_json, fit_error, error, "
                   "timings_json, width, height, pixel_size_um) "
                   "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)")
        ->bind(1, e.path).bind(2, e.sha256).bind(3, gene).bind(4, e.section).bind(5, status_name(e.status))
        .bind(6, json_text(flags))
        .bind(7, e.fit.is_null() ? std::optional<std::string>() : std::optional<std::string>(json_text(e.fit)))
        .bind(8, e.fit_error).bind(9, e.error).bind(10, json_text(e.timings)).bind(11, e.width).bind(12, e.height)
        .bind(13, e.pixel_size_um)
        .run();
    const std::int64_t id = impl_->connection.last_insert_rowid();
    if (e.counts) impl_->insert_counts(id, *e.counts);
    if (e.encoded_counts) impl_->insert_counts(id, *e.encoded_counts);
    for (const DerivedSummary& summary : e.summaries) put_summary(id, summary.kind, summary.bytes);
    if (e.section) impl_->count_section_change(*e.section);
    ids.push_back(id);
  }
  t.commit();
  return ids;
}

void Database::update_image_fit(std::int64_t image_id, const nlohmann::json& fit, std::optional<double> fit_error,
                                ImageStatus status, const std::vector<std::string>& flags, const CountGrid& counts) {
  impl_->require_writable("update a fit");
  ImageRecord r = image(image_id);
  if (status == ImageStatus::failed || !r.section)
    throw Error(fmt::format("image {}: a corrected fit needs a counted status and a section", image_id));
  r.status = status;
  r.counts = counts;
  impl_->check_counts(r, section(*r.section));
  sql::Transaction t(impl_->connection);
  impl_->prepare("DELETE FROM counts WHERE image_id = ?1")->bind(1, image_id).run();
  impl_->prepare("DELETE FROM summaries WHERE image_id = ?1")->bind(1, image_id).run();
  impl_->prepare("UPDATE images SET fit_json = ?2, fit_error = ?3, status = ?4, flags_json = ?5, error = '' "
                 "WHERE id = ?1")
      ->bind(1, image_id).bind(2, json_text(fit)).bind(3, fit_error).bind(4, status_name(status))
      .bind(5, json_text(nlohmann::json(flags))).run();
  impl_->insert_counts(image_id, counts);
  impl_->count_section_change(*r.section);
  t.commit();
}

std::optional<std::int64_t> Database::image_with_hash(std::string_view sha256) const {
  auto s = impl_->prepare("SELECT id FROM images WHERE sha256 = ?1");
  s->bind(1, sha256);
  if (!s->step()) return std::nullopt;
  return s->int64(0);
}

std::unordered_set<std::string> Database::image_hashes() const {
  auto s = impl_->prepare("SELECT sha256 FROM images");
  std::unordered_set<std::string> out;
  while (s->step()) out.insert(s->text(0));
  return out;
}

ImageRecord Database::image(std::int64_t id) const {
  auto s = impl_->prepare(fmt::format("SELECT {} FROM images i JOIN genes g ON g.id = i.gene_id WHERE i.id = ?1",
                                       image_columns(impl_->schema_version)));
  s->bind(1, id);
  if (!s->step()) throw Error(fmt::format("{}: no image {}", impl_->file.string(), id));
  return read_image_row(*s);
}

std::vector<ImageRecord> Database::images(std::optional<GeneId> gene, std::optional<int> section) const {
  auto s = impl_->prepare(fmt::format(
      "SELECT {} FROM images i JOIN genes g ON g.id = i.gene_id "
      "WHERE (?1 IS NULL OR i.gene_id = ?1) AND (?2 IS NULL OR i.section = ?2) ORDER BY i.id",
      image_columns(impl_->schema_version)));
  if (gene) s->bind(1, gene->value);
  s->bind(2, section);
  std::vector<ImageRecord> out;
  while (s->step()) out.push_back(read_image_row(*s));
  return out;
}

std::map<ImageStatus, int> Database::status_counts() const {
  auto s = impl_->prepare("SELECT status, count(*) FROM images GROUP BY status");
  std::map<ImageStatus, int> out;
  while (s->step()) out[parse_status(s->text(0))] = s->int32(1);
  return out;
}

void Database::set_preferred_image(std::int64_t image_id) {
  impl_->require_writable("choose an image");
  const ImageRecord r = image(image_id);
  if (r.status == ImageStatus::failed) throw Error(fmt::format("image {} failed and has no counts to use", image_id));
  sql::Transaction t(impl_->connection);
  impl_->prepare("UPDATE images SET preferred = 0 WHERE gene_id = (SELECT gene_id FROM images WHERE id = ?1) "
                 "AND section = ?2")
      ->bind(1, image_id).bind(2, r.section).run();
  impl_->prepare("UPDATE images SET preferred = 1 WHERE id = ?1")->bind(1, image_id).run();
  impl_->count_section_change(*r.section);
  t.commit();
}

// --- expression

namespace {
constexpr const char* kChoiceColumns = "g.id, g.name, i.id, i.status, i.preferred, i.fit_error";
ExpressionRef read_choice_row(const sql::Statement& s, int candidates_column) {
  ExpressionRef r;
  r.gene = GeneId(s.int32(0));
  r.gene_name = s.text(1);
  r.image_id = s.int64(2);
  r.status = parse_status(s.text(3));
  r.preferred = s.int64(4) != 0;
  if (!s.is_null(5)) r.fit_error = s.real(5);
  r.candidates = s.int32(candidates_column);
  return r;
}
}  // namespace

std::optional<ExpressionRef> Database::chosen_image(GeneId gene, int section_number, ImagePolicy policy) const {
  auto s = impl_->prepare(fmt::format(
      "SELECT {}, count(*) OVER () FROM images i JOIN genes g ON g.id = i.gene_id "
      "WHERE i.gene_id = ?2 AND i.section = ?3 AND {} ORDER BY {} LIMIT 1",
      kChoiceColumns, kEligible, kChoiceOrder));
  s->bind(1, policy == ImagePolicy::allow_flagged ? 1 : 0).bind(2, gene.value).bind(3, section_number);
  if (!s->step()) return std::nullopt;
  return read_choice_row(*s, 6);
}

std::vector<ExpressionRef> Database::expressions(int section_number, ImagePolicy policy) const {
  auto s = impl_->prepare(fmt::format(
      "SELECT * FROM (SELECT {}, row_number() OVER w AS rank, count(*) OVER (PARTITION BY i.gene_id) AS n "
      "FROM images i JOIN genes g ON g.id = i.gene_id WHERE i.section = ?2 AND {} "
      "WINDOW w AS (PARTITION BY i.gene_id ORDER BY {})) WHERE rank = 1 ORDER BY 2",
      kChoiceColumns, kEligible, kChoiceOrder));
  s->bind(1, policy == ImagePolicy::allow_flagged ? 1 : 0).bind(2, section_number);
  std::vector<ExpressionRef> out;
  while (s->step()) out.push_back(read_choice_row(*s, 7));
  return out;
}

CountGrid Database::image_counts(std::int64_t image_id, int level) const {
  auto s = impl_->prepare("SELECT data FROM counts WHERE image_id = ?1 AND level = ?2");
  s->bind(1, image_id).bind(2, level);
  if (!s->step())
    throw Error(fmt::format("{}: image {} has no counts at level {}", impl_->file.string(), image_id, level));
  return decode_counts(s->blob(0), fmt::format("{} image {} level {}", impl_->file.string(), image_id, level));
}

std::vector<std::uint8_t> Database::counts_blob(std::int64_t image_id, int level) const {
  auto s = impl_->prepare("SELECT data FROM counts WHERE image_id = ?1 AND level = ?2");
  s->bind(1, image_id).bind(2, level);
  if (!s->step())
    throw Error(fmt::format("{}: image {} has no counts at level {}", impl_->file.string(), image_id, level));
  return s->blob(0);
}

std::vector<CellCounts> Database::image_counts_range(std::int64_t image_id, int level, std::size_t first,
                                                     std::size_t last) const {
  const auto row = impl_->counts_row(image_id, level);
  const std::string source = fmt::format("{} image {} level {}", impl_->file.string(), image_id, level);
  sqlite3_blob* blob = nullptr;
  if (sqlite3_blob_open(impl_->connection.handle(), "main", "counts", "data", row.row, 0, &blob) != SQLITE_OK)
    impl_->connection.fail(fmt::format("cannot open the counts of {}", source));
  const std::unique_ptr<sqlite3_blob, int (*)(sqlite3_blob*)> guard(blob, sqlite3_blob_close);
  const ByteReader read = [&](std::size_t offset, std::span<std::uint8_t> out) {
    if (offset + out.size() > row.size ||
        sqlite3_blob_read(blob, out.data(), static_cast<int>(out.size()), static_cast<int>(offset)) != SQLITE_OK)
      throw Error(fmt::format("{}: cannot read {} bytes at {}", source, out.size(), offset));
  };
  return decode_range(read, read_layout(read, row.size, source), first, last, source);
}

CountGrid Database::gene_counts(std::string_view gene, int section_number, int level, ImagePolicy policy) const {
  const auto info = find_gene(gene);
  if (!info) throw Error(fmt::format("{}: no gene '{}'", impl_->file.string(), gene));
  const auto choice = chosen_image(info->id, section_number, policy);
  if (!choice)
    throw Error(fmt::format("{}: gene {} has no usable image at section {}", impl_->file.string(), info->name,
                            section_number));
  return image_counts(choice->image_id, level);
}

std::size_t Database::counts_bytes(std::int64_t image_id, int level) const {
  return impl_->counts_row(image_id, level).size;
}

void Database::put_summary(std::int64_t image_id, std::string_view kind, std::span<const std::uint8_t> bytes) {
  impl_->require_writable("store a summary");
  impl_->prepare("INSERT OR REPLACE INTO summaries(image_id, kind, data) VALUES (?1, ?2, ?3)")
      ->bind(1, image_id).bind(2, kind).bind_blob(3, bytes).run();
}

std::optional<std::vector<std::uint8_t>> Database::summary(std::int64_t image_id, std::string_view kind) const {
  auto s = impl_->prepare("SELECT data FROM summaries WHERE image_id = ?1 AND kind = ?2");
  s->bind(1, image_id).bind(2, kind);
  if (!s->step()) return std::nullopt;
  return s->blob(0);
}

void Database::check_integrity() const {
  std::string report;
  {
    auto s = impl_->prepare("PRAGMA integrity_check");
    while (s->step())
      if (s->text(0) != "ok") report += s->text(0) + "; ";
  }
  {
    auto s = impl_->prepare("PRAGMA foreign_key_check");
    while (s->step()) report += fmt::format("foreign key violation in {} row {}; ", s->text(0), s->int64(1));
  }
  if (!report.empty()) throw Error(fmt::format("{}: integrity check failed: {}", impl_->file.string(), report));
}

}  // namespace geneatlas::store
