#pragma once
// Shared data of the store's tests (and the pipeline's): small sections, deterministic
// counts, temporary folders.
#include <filesystem>
#include <string>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/store/database.h"

namespace geneatlas::test {

// Small test sections: a 2 x 2 grid (section 1) and a single-crease 3 x 2 grid (section 2).
atlas::Atlas test_section(int number);

// Deterministic counts for a seed at a section with `num_level0_quads` quads at level 0.
store::CountGrid fake_counts(int num_level0_quads, unsigned seed, int level = store::kFineLevel);

// An empty folder under the system's temp folder named after `tag`, the process and the
// running test; removed and re-created.
std::filesystem::path fresh_temp_dir(const std::string& tag);

void write_text_file(const std::filesystem::path& file, const std::string& text);

}  // namespace geneatlas::test
