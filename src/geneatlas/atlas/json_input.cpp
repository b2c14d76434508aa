#include "geneatlas/atlas/json_input.h"

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas {
namespace {

struct TooDeep {};

}  // namespace

nlohmann::json parse_json(std::string_view text, const std::string& source, int max_depth) {
  // The callback sees each container open at the depth of its parent (0 for the outermost).
  const nlohmann::json::parser_callback_t limit = [max_depth](int depth, nlohmann::json::parse_event_t event,
                                                               nlohmann::json&) {
    if ((event == nlohmann::json::parse_event_t::object_start || event == nlohmann::json::parse_event_t::array_start) &&
        depth >= max_depth)
      throw TooDeep{};
    return true;
  };
  try {
    return nlohmann::json::parse(text, limit);
  } catch (const TooDeep&) {
    throw Error(fmt::format("{}: JSON nests deeper than {} levels", source, max_depth));
  } catch (const nlohmann::json::exception& e) {
    throw Error(fmt::format("{}: not valid JSON ({})", source, e.what()));
  }
}

std::int64_t json_integer(const nlohmann::json& value, std::int64_t min, std::int64_t max, const std::string& what) {
  if (!value.is_number_integer())
    throw Error(fmt::format("{} must be an integer, not {}", what, value.dump().substr(0, 40)));
  const bool fits = value.is_number_unsigned()
                        ? max >= 0 && value.get<std::uint64_t>() <= static_cast<std::uint64_t>(max) &&
                              (min <= 0 || value.get<std::uint64_t>() >= static_cast<std::uint64_t>(min))
                        : value.get<std::int64_t>() >= min && value.get<std::int64_t>() <= max;
  if (!fits) throw Error(fmt::format("{} = {} is outside [{}, {}]", what, value.dump(), min, max));
  return value.is_number_unsigned() ? static_cast<std::int64_t>(value.get<std::uint64_t>()) : value.get<std::int64_t>();
}

nlohmann::json read_json_file(const std::filesystem::path& file, std::uint64_t max_bytes, int max_depth) {
  return parse_json(read_text_file(file, max_bytes), file.string(), max_depth);
}

}  // namespace geneatlas
