#include "geneatlas/server/web_assets.h"

#include <algorithm>
#include <string>

#include <fmt/format.h>

#include "geneatlas/core/text.h"
#include "geneatlas/server/http_error.h"

namespace geneatlas::server {
namespace {

std::string_view content_type_of(std::string_view name) {
  static constexpr std::pair<std::string_view, std::string_view> kTypes[] = {
      {".html", "text/html; charset=utf-8"}, {".js", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},   {".svg", "image/svg+xml"},
      {".png", "image/png"},                 {".json", "application/json"},
      {".ico", "image/x-icon"}};
  for (const auto& [extension, type] : kTypes)
    if (name.ends_with(extension)) return type;
  return "application/octet-stream";
}

// Quoted for an error message, cut short, with control characters and non-ASCII bytes escaped.
std::string printable(std::string_view path) {
  std::string out;
  for (char c : path.substr(0, 80)) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f)
      out += fmt::format("\\x{:02x}", static_cast<unsigned char>(c));
    else out += c;
  }
  return out;
}

void check_safe(std::string_view path) {
  // Overlong forms such as %c0%ae ("." in two bytes) are not UTF-8, nor is anything else
  // that names no file here.
  if (!is_valid_utf8(path)) throw bad_request(fmt::format("asset path \"{}\" is not UTF-8 text", printable(path)));
  for (char c : path)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f || c == '\\')
      throw bad_request(fmt::format("asset path \"{}\" has a control character or backslash", printable(path)));
  // Servers that decode twice would turn "%252e" into "."; refuse what is still encoded.
  if (path.find('%') != std::string_view::npos)
    throw bad_request(fmt::format("asset path \"{}\" is still percent-encoded after decoding", printable(path)));
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view segment = path.substr(start, end - start);
    if (segment == "." || segment == "..")
      throw bad_request(fmt::format("asset path \"{}\" has a \"{}\" segment", printable(path), segment));
    start = end + 1;
  }
}

}  // namespace

WebAsset find_web_asset(std::string_view url_path) {
  check_safe(url_path);
  std::string_view name = url_path;
  while (name.starts_with('/')) name.remove_prefix(1);
  if (name.empty()) name = "index.html";
  static const std::vector<EmbeddedFile> files = embedded_web_files();
  for (const EmbeddedFile& f : files)
    if (f.name == name) return {f.name, f.bytes, content_type_of(f.name)};
  throw not_found(fmt::format("no page asset \"{}\"", printable(url_path)));
}

}  // namespace geneatlas::server
