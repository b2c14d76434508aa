#pragma once
// A stand-in for the real image processor, so the store and the ingest engine are tested
// without image analysis or fitting. A "fake image" is a small text file:
//   FAKE <section> <seed>      counted: counts drawn from <seed> (fake_counts)
//   FLAG <section> <seed> <reason>   counted but flagged with <reason>
//   NOTBRAIN                   failed: returned as a failed entry ("no brain tissue")
//   anything else              damaged: the processor throws geneatlas::Error
#include <chrono>
#include <filesystem>
#include <map>
#include <string>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/store/ingest.h"

namespace geneatlas::test {

// Small test sections: a 2 x 2 grid (section 1) and a single-crease 3 x 2 grid (section 2).
atlas::Atlas test_section(int number);

// Deterministic counts for a seed at a section with `num_level0_quads` quads at level 0.
store::CountGrid fake_counts(int num_level0_quads, unsigned seed, int level = store::kFineLevel);

// The processor; `delay` is slept per image to make runs long enough to interrupt.
store::ImageProcessor fake_processor(std::map<int, int> level0_quads_by_section,
                                     std::chrono::milliseconds delay = std::chrono::milliseconds(0));

// An empty folder under the system's temp folder named after `tag`, the process and the
// running test; removed and re-created.
std::filesystem::path fresh_temp_dir(const std::string& tag);

void write_text_file(const std::filesystem::path& file, const std::string& text);

}  // namespace geneatlas::test
