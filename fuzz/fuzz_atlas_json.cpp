// The atlas JSON reader (atlas/atlas.h, docs/formats.md), and writing back what it accepts.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace geneatlas;
  try {
    const nlohmann::json json = parse_json({reinterpret_cast<const char*>(data), size}, "fuzz.json");
    const atlas::Atlas atlas = atlas::atlas_from_json(json, "fuzz.json");
    // What was accepted round-trips.
    const atlas::Atlas again = atlas::atlas_from_json(parse_json(atlas::to_json(atlas).dump(), "again"), "again");
    if (again.mesh.quads != atlas.mesh.quads) __builtin_trap();
  } catch (const Error&) {
  }
  return 0;
}
