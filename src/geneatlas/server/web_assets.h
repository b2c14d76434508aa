#pragma once
// The page's files (web/), compiled into the binary by cmake/EmbedFiles.cmake, looked up
// by URL path. Only names that were embedded can be served, so no URL reaches the file
// system; paths that try to leave the folder are refused outright.
#include <string_view>
#include <vector>

#include "geneatlas/core/embedded_file.h"

namespace geneatlas::server {

struct WebAsset {
  std::string_view name;          // e.g. "index.html", "js/paint.js"
  std::string_view bytes;
  std::string_view content_type;  // from the name's extension
};

// Generated at build time from web/*, names relative to web/.
std::vector<EmbeddedFile> embedded_web_files();

// The asset for a decoded URL path ("/" -> index.html). Throws HttpError 400 for a path
// with a "." or ".." segment, a backslash, a NUL or other control character, or an
// encoded byte that decodes to one of these; 404 for a name that was not embedded.
WebAsset find_web_asset(std::string_view url_path);

}  // namespace geneatlas::server
