#pragma once
// Checks on text from outside (file contents, names), before it is stored or served.
#include <string_view>

namespace geneatlas {

// Whether `text` is well-formed UTF-8 (no overlong forms, surrogates or code points
// above U+10FFFF).
bool is_valid_utf8(std::string_view text);

}  // namespace geneatlas
