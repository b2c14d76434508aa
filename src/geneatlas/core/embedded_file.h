#pragma once
// A file compiled into the binary by cmake/EmbedFiles.cmake.
#include <string_view>

namespace geneatlas {

struct EmbeddedFile {
  std::string_view name;   // path relative to the embedded folder
  std::string_view bytes;  // contents (NUL-terminated beyond the view)
};

}  // namespace geneatlas
