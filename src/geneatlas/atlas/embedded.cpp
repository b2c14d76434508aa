#include "geneatlas/atlas/embedded.h"

#include <algorithm>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"

namespace geneatlas::atlas {

const std::vector<Atlas>& default_atlas_set() {
  static const std::vector<Atlas> set = [] {
    std::vector<Atlas> atlases;
    for (const EmbeddedFile& file : embedded_atlas_files())
      atlases.push_back(atlas_from_json(parse_json(file.bytes, std::string(file.name)), std::string(file.name)));
    std::sort(atlases.begin(), atlases.end(),
              [](const Atlas& a, const Atlas& b) { return a.section < b.section; });
    return atlases;
  }();
  if (set.empty()) throw Error("this build of geneatlas embeds no default atlas: pass --atlas FILE");
  return set;
}

const Atlas& default_section(int section) {
  const auto& set = default_atlas_set();
  for (const Atlas& a : set)
    if (a.section == section) return a;
  std::vector<int> numbers;
  for (const Atlas& a : set) numbers.push_back(a.section);
  throw Error(fmt::format("no default atlas section {}; the sections are {}", section,
                          fmt::join(numbers, ", ")));
}

std::vector<Atlas> atlas_set_or_default(const std::string& path) {
  return path.empty() ? default_atlas_set() : load_atlas_set(path);
}

}  // namespace geneatlas::atlas
