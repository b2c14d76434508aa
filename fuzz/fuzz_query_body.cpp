// The body of POST /api/query (server/query_request.h), read as the server reads it, over
// the default atlas's section 6.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_section.h"
#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"
#include "geneatlas/server/query_request.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace geneatlas;
  static const server::SectionViews& sections = fuzz::sections();
  try {
    const nlohmann::json body = parse_json({reinterpret_cast<const char*>(data), size}, "request body", 32);
    server::parse_query_request(body, sections, {1000});
  } catch (const Error&) {
  }
  return 0;
}
