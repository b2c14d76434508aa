#pragma once
// The default atlas set (data/atlas/*.json, built from the Allen CCFv3 by
// `geneatlas atlas build`), compiled into the library so that no file is needed at run time.
#include <string_view>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/core/embedded_file.h"

namespace geneatlas::atlas {

// Raw embedded files, sorted by name (generated at build time).
std::vector<EmbeddedFile> embedded_atlas_files();

// The embedded sections, sorted by section number; throws geneatlas::Error when the build
// embedded none.
const std::vector<Atlas>& default_atlas_set();

// The embedded section numbered `section`; throws geneatlas::Error naming the valid ones.
const Atlas& default_section(int section);

// `path` when given, else the embedded default set.
std::vector<Atlas> atlas_set_or_default(const std::string& path);

}  // namespace geneatlas::atlas
