#include "geneatlas/server/database_backend.h"

#include <algorithm>
#include <set>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "geneatlas/image/decode.h"
#include "geneatlas/query/query.h"
#include "geneatlas/server/http_error.h"
#include "geneatlas/pipeline/recount.h"

namespace geneatlas::server {
namespace {

// Runs `read` on the database. A geneatlas::Error that is no HttpError comes from what
// the database holds (damaged counts, a malformed JSON column): the server's fault, 500.
template <class Read>
auto from_database(Read&& read) -> decltype(read()) {
  try {
    return read();
  } catch (const HttpError&) {
    throw;
  } catch (const Error& e) {
    throw HttpError(500, fmt::format("the database holds damaged data: {}", e.what()));
  }
}

}  // namespace

// A pooled connection, handed back when it goes out of scope.
class DatabaseBackend::Connection {
 public:
  Connection(const DatabaseBackend& owner, store::Database db) : owner_(owner), db_(std::move(db)) {}
  ~Connection() {
    if (!db_) return;
    std::lock_guard lock(owner_.mutex_);
    owner_.idle_.push_back(std::move(*db_));
  }
  Connection(Connection&& other) noexcept : owner_(other.owner_), db_(std::move(other.db_)) { other.db_.reset(); }
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  Connection& operator=(Connection&&) = delete;
  store::Database& operator*() { return *db_; }
  store::Database* operator->() { return &*db_; }

 private:
  const DatabaseBackend& owner_;
  std::optional<store::Database> db_;
};

// A section's query source, borrowed for one query and handed back to the section's pool
// unless the section's data changed meanwhile.
class DatabaseBackend::SourceLease {
 public:
  SourceLease(const DatabaseBackend& owner, int section, std::int64_t changes, std::unique_ptr<query::DatabaseSource> source)
      : owner_(owner), section_(section), changes_(changes), source_(std::move(source)) {}
  ~SourceLease() {
    std::lock_guard lock(owner_.mutex_);
    SectionSources& pool = owner_.sources_[section_];
    if (pool.changes == changes_) pool.idle.push_back(std::move(source_));
  }
  SourceLease(const SourceLease&) = delete;
  SourceLease& operator=(const SourceLease&) = delete;
  const query::DatabaseSource* operator->() const { return source_.get(); }
  const query::DatabaseSource& operator*() const { return *source_; }

 private:
  const DatabaseBackend& owner_;
  int section_;
  std::int64_t changes_;
  std::unique_ptr<query::DatabaseSource> source_;
};

DatabaseBackend::DatabaseBackend(std::filesystem::path file) : file_(std::move(file)) {
  idle_.push_back(store::Database::open(file_, store::OpenMode::read_only));
}

DatabaseBackend::Connection DatabaseBackend::connect() const {
  {
    std::lock_guard lock(mutex_);
    if (!idle_.empty()) {
      store::Database db = std::move(idle_.back());
      idle_.pop_back();
      return Connection(*this, std::move(db));
    }
  }
  return Connection(*this, store::Database::open(file_, store::OpenMode::read_only));
}

std::vector<atlas::Atlas> DatabaseBackend::sections() const {
  auto db = connect();
  std::vector<atlas::Atlas> out;
  for (const store::SectionInfo& s : db->sections()) out.push_back(db->section_atlas(s.number));
  return out;
}

store::GeneInfo DatabaseBackend::gene(store::Database& db, const std::string& name) const {
  auto found = db.find_gene(name);
  if (!found) throw not_found(fmt::format("no gene \"{}\" in the database", name.substr(0, 80)));
  return *found;
}

store::ImageRecord DatabaseBackend::record(store::Database& db, std::int64_t id) const {
  try {
    return db.image(id);
  } catch (const Error&) {
    throw not_found(fmt::format("no image {}", id));
  }
}

ImageSummary DatabaseBackend::summary(store::Database& db, const store::ImageRecord& r) const {
  ImageSummary s;
  s.id = r.id;
  s.gene = r.gene;
  s.section = r.section.value_or(0);
  s.file = r.path;
  s.status = store::status_name(r.status);
  s.flags = r.flags;
  s.fit_error = r.fit_error;
  s.width = r.width;
  s.pixel_size_um = r.pixel_size_um;
  s.height = r.height;
  s.corrected = r.fit.is_object() && r.fit.contains("corrected");
  if (r.section && r.status != store::ImageStatus::failed) {
    if (const auto g = db.find_gene(r.gene)) {
      const auto chosen = db.chosen_image(g->id, *r.section);  // the queries' choice
      s.used = chosen && chosen->image_id == r.id;
    }
    for (const store::CellCounts& c : db.image_counts(r.id, 0).quads) s.cells += static_cast<std::int64_t>(store::total(c));
  }
  return s;
}

std::vector<GeneSummary> DatabaseBackend::genes_with_prefix(std::string_view prefix, int limit) const {
  return from_database([&] {
    auto db = connect();
    std::vector<GeneSummary> out;
    for (const store::GeneInfo& g : db->genes_with_prefix(prefix, limit, store::Database::GeneListing::with_counted_images)) {
      std::set<int> sections;
      for (const store::ImageRecord& r : db->images(g.id))
        if (r.section) sections.insert(*r.section);
      out.push_back({g.name, g.aliases, {sections.begin(), sections.end()}});
    }
    return out;
  });
}

ExpressionMap DatabaseBackend::expression(const std::string& name, int section, int level) const {
  return from_database([&] {
    auto db = connect();
    const store::GeneInfo g = gene(*db, name);
    const auto chosen = db->chosen_image(g.id, section, store::ImagePolicy::allow_flagged);
    if (!chosen) throw not_found(fmt::format("{} has no image at section {}", g.name, section));
    ExpressionMap map;
    map.image = chosen->image_id;
    for (const store::CellCounts& c : db->image_counts(chosen->image_id, level).quads) {
      const std::uint64_t n = store::total(c);
      map.average.push_back(n ? std::optional<double>(store::average_level(c)) : std::nullopt);
      map.cells.push_back(static_cast<std::uint32_t>(n));
    }
    return map;
  });
}

std::vector<ImageSummary> DatabaseBackend::images(const std::optional<std::string>& name, std::optional<int> section) const {
  return from_database([&] {
    auto db = connect();
    std::optional<GeneId> id;
    if (name) id = gene(*db, *name).id;
    std::vector<ImageSummary> out;
    for (const store::ImageRecord& r : db->images(id, section)) out.push_back(summary(*db, r));
    return out;
  });
}

ImageSummary DatabaseBackend::image(std::int64_t id) const {
  return from_database([&] {
    auto db = connect();
    return summary(*db, record(*db, id));
  });
}

cv::Mat DatabaseBackend::image_pixels(std::int64_t id) const {
  auto db = connect();
  const store::ImageRecord r = record(*db, id);
  // The ingest's decoder with its limits: the file may have changed into anything.
  cv::Mat pixels;
  try {
    pixels = image::load_image(r.path);
  } catch (const Error& e) {
    throw not_found(fmt::format("image {}: its file cannot be shown: {}", id, e.what()));
  }
  if (pixels.depth() == CV_16U) pixels.convertTo(pixels, CV_8U, 1.0 / 257);
  return pixels;
}

Positions DatabaseBackend::fitted_control_points(std::int64_t id) const {
  auto db = connect();
  const store::ImageRecord r = record(*db, id);
  try {
    return pipeline::fit_vertices(r.fit, fmt::format("image {}", id));
  } catch (const Error& e) {
    throw not_found(e.what());
  }
}

OpenedDatabase open_database(const std::filesystem::path& file) {
  auto backend = std::make_shared<DatabaseBackend>(file);
  return {backend->sections(), backend};
}

ImageSummary DatabaseBackend::save_fit(std::int64_t id, const Positions& control_points) {
  std::lock_guard write_lock(write_mutex_);
  record(*connect(), id);
  std::optional<store::Database> db;
  try {
    db = store::Database::open(file_, store::OpenMode::read_write);
    pipeline::recount_image(*db, id, control_points);
  } catch (const Error& e) {
    // The points were checked against the image already: what is left is the image file
    // (missing, changed since the ingest) or the database refusing the write.
    throw HttpError(409, e.what());
  }
  return summary(*db, db->image(id));
}

DatabaseBackend::SourceLease DatabaseBackend::query_source(store::Database& db, int section) const {
  if (!db.has_section(section)) throw not_found(fmt::format("the database has no section {}", section));
  // Read before the source is built, so that a source is never older than its count.
  const std::int64_t changes = db.section_changes(section);
  {
    std::lock_guard lock(mutex_);
    SectionSources& pool = sources_[section];
    if (pool.changes != changes) pool = {changes, {}};
    if (!pool.idle.empty()) {
      std::unique_ptr<query::DatabaseSource> source = std::move(pool.idle.back());
      pool.idle.pop_back();
      return SourceLease(*this, section, changes, std::move(source));
    }
  }
  // Its own connection: a source reads level-5 data of its candidates while it is used.
  auto source = std::make_unique<query::DatabaseSource>(
      std::make_shared<const store::Database>(store::Database::open(file_, store::OpenMode::read_only)), section);
  return SourceLease(*this, section, changes, std::move(source));
}

QueryAnswer DatabaseBackend::query(const QueryRequest& request) const {
  return from_database([&] {
    auto db = connect();
    const SourceLease source = query_source(*db, request.section);
    query::Query q;
    q.section = request.section;
    for (int id : request.region_ids) q.regions.push_back(source->atlas().regions[source->atlas().region_index(id)].name);
    if (request.region_paint) q.painted.push_back(*request.region_paint);
    switch (request.target) {
      case QueryRequest::Target::uniform:
        q.target = query::UniformTarget{request.uniform_level};
        break;
      case QueryRequest::Target::paint:
        q.target = request.paint;
        break;
      case QueryRequest::Target::gene: {
        const store::GeneInfo g = gene(*db, request.gene);
        if (source->find_gene(g.name) < 0)
          throw not_found(fmt::format("{} has no usable image at section {}", g.name, request.section));
        q.target = query::GeneTarget{g.name};
        break;
      }
    }
    q.norm = request.norm == "chi2" ? query::Norm::chi2 : query::Norm::l1;
    q.top_k = request.top;
    q.exhaustive = request.exhaustive;
    q.level = request.level;
    QueryAnswer answer;
    answer.engine = request.exhaustive || request.level < query::kFinestLevel ? "exhaustive" : "multi-resolution";
    for (const query::Match& m : query::run_query(*source, q).matches) answer.results.push_back({m.gene, m.error});
    return answer;
  });
}

}  // namespace geneatlas::server
