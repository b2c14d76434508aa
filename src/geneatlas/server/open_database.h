#pragma once
// `serve --db`: the sections and the ExpressionBackend of an expression database.
#include <filesystem>
#include <memory>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/server/expression_backend.h"

namespace geneatlas::server {

struct OpenedDatabase {
  std::vector<atlas::Atlas> sections;  // the database's atlas sections, by number
  std::shared_ptr<ExpressionBackend> backend;
};

// Throws geneatlas::Error when the file is not a geneatlas database.
OpenedDatabase open_database(const std::filesystem::path& file);

}  // namespace geneatlas::server
