#pragma once
// The ExpressionBackend over an expression database (store::Database) and the query
// engine: what `geneatlas serve --db DB` answers with.
//
// Each request thread borrows its own read-only SQLite connection from a pool (WAL mode
// lets them read while an ingest writes). Queries run on an in-memory query source per
// section, built from the database on first use and rebuilt when the images chosen for
// the section change (an ingest added one).
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/query/memory_source.h"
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
  Connection connect() const;
  store::GeneInfo gene(store::Database& db, const std::string& name) const;
  store::ImageRecord record(store::Database& db, std::int64_t id) const;
  ImageSummary summary(store::Database& db, const store::ImageRecord& record) const;
  std::shared_ptr<const query::InMemorySource> query_source(store::Database& db, int section) const;

  std::filesystem::path file_;
  mutable std::mutex mutex_;
  mutable std::vector<store::Database> idle_;  // read-only connections not in use
  struct CachedSource {
    std::vector<std::int64_t> image_ids;  // the images it was built from, by gene name
    std::shared_ptr<const query::InMemorySource> source;
  };
  mutable std::map<int, CachedSource> sources_;
};

}  // namespace geneatlas::server
