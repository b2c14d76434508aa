#pragma once
// The ExpressionBackend over an expression database (store::Database) and the query
// engine: what `geneatlas serve --db DB` answers with.
//
// Each request thread borrows its own read-only SQLite connection from a pool (WAL mode
// lets them read while an ingest writes). Queries run on the query module's
// DatabaseSource (query/store_source.h), the same source as the CLI's: one per running
// query (a source is used by one thread at a time), kept in a pool per section and
// replaced when the section's data change: the store counts each write that changes them
// (store::Database::section_changes: an ingest adding an image, a corrected fit re-counted,
// an image preferred), whichever process made it. Saving a corrected fit opens a
// read-write connection for the one transaction of pipeline::recount_image.
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/query/store_source.h"
#include "geneatlas/server/expression_backend.h"
#include "geneatlas/server/open_database.h"
#include "geneatlas/store/database.h"

namespace geneatlas::server {

class DatabaseBackend final : public ExpressionBackend {
 public:
  // Opens `file` read-only (throws geneatlas::Error when it is not a geneatlas database).
  explicit DatabaseBackend(std::filesystem::path file);

  // The database's atlas sections, sorted by number: what the server serves.
  std::vector<atlas::Atlas> sections() const;

  std::vector<GeneSummary> genes_with_prefix(std::string_view prefix, int limit) const override;
  ExpressionMap expression(const std::string& gene, int section, int level) const override;
  std::vector<ImageSummary> images(const std::optional<std::string>& gene, std::optional<int> section) const override;
  ImageSummary image(std::int64_t id) const override;
  cv::Mat image_pixels(std::int64_t id) const override;
  Positions fitted_control_points(std::int64_t id) const override;
  ImageSummary save_fit(std::int64_t id, const Positions& control_points) override;
  QueryAnswer query(const QueryRequest& request) const override;

 private:
  class Connection;
  class SourceLease;
  Connection connect() const;
  store::GeneInfo gene(store::Database& db, const std::string& name) const;
  store::ImageRecord record(store::Database& db, std::int64_t id) const;
  ImageSummary summary(store::Database& db, const store::ImageRecord& record) const;
  SourceLease query_source(store::Database& db, int section) const;

  std::filesystem::path file_;
  mutable std::mutex mutex_;
  mutable std::vector<store::Database> idle_;  // read-only connections not in use
  // A section's sources, built when its change count was `changes`.
  struct SectionSources {
    std::int64_t changes = -1;
    std::vector<std::unique_ptr<query::DatabaseSource>> idle;
  };
  mutable std::map<int, SectionSources> sources_;
  std::mutex write_mutex_;  // one corrected fit saved at a time
};

}  // namespace geneatlas::server
