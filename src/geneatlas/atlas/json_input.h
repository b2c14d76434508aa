#pragma once
// JSON from outside (files, request bodies, database columns), parsed with a nesting
// limit. nlohmann's parser itself is iterative, but copying, comparing and dumping a value
// recurse, so a document nested 100,000 deep would overflow the stack afterwards.
// Shared by every JSON reader of the program (atlas is the lowest module with nlohmann).
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "geneatlas/core/file_input.h"

namespace geneatlas {

// Objects and arrays nested deeper than this are refused. The deepest JSON geneatlas
// writes or reads (the Allen ontology: a structure's children array per level) nests 26.
inline constexpr int kMaxJsonDepth = 64;

// Parses `text`; throws geneatlas::Error "SOURCE: not valid JSON (...)" for malformed
// JSON and numbers out of the double range (1e999), "SOURCE: JSON nests deeper than N
// levels" beyond `max_depth`.
nlohmann::json parse_json(std::string_view text, const std::string& source, int max_depth = kMaxJsonDepth);

// `value` as an integer in [min, max]. Throws geneatlas::Error "WHAT must be an integer"
// for anything but a JSON integer (1e3 and 3.0 included) and "WHAT = V is outside [MIN,
// MAX]" beyond the range (so 2^32 is refused, not wrapped to 0 by a narrowing get<int>).
std::int64_t json_integer(const nlohmann::json& value, std::int64_t min, std::int64_t max, const std::string& what);

// read_text_file then parse_json, the file naming the input.
nlohmann::json read_json_file(const std::filesystem::path& file, std::uint64_t max_bytes = kMaxInputFileBytes,
                              int max_depth = kMaxJsonDepth);

}  // namespace geneatlas
