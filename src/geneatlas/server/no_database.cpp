// open_database for builds without the store and query modules (src/geneatlas/server/CMakeLists.txt).
#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/server/open_database.h"

namespace geneatlas::server {

OpenedDatabase open_database(const std::filesystem::path& file) {
  throw Error(fmt::format("--db {}: this build has no store module; serve without --db for the atlas endpoints",
                          file.string()));
}

}  // namespace geneatlas::server
