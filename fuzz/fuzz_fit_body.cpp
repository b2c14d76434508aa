// The body of PUT /api/images/{id}/fit (server/overlay.h), on an image of 2000 x 1500
// pixels fitted with the default atlas's section 6.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_section.h"
#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"
#include "geneatlas/server/overlay.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace geneatlas;
  static const server::SectionViews& sections = fuzz::sections();
  static const Positions fitted = fuzz::fitted_control_points();
  try {
    const nlohmann::json body = parse_json({reinterpret_cast<const char*>(data), size}, "request body", 32);
    const Positions points = server::parse_corrected_fit(body, sections.at(6), 2000, 1500, fitted);
    if (!points.allFinite()) __builtin_trap();
  } catch (const Error&) {
  }
  return 0;
}
