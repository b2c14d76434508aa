#pragma once
// A stand-in for the real image processor, so the ingest engines are tested without image
// analysis or fitting. A "fake image" is a small text file:
//   FAKE <section> <seed>      counted: counts drawn from <seed> (test::fake_counts)
//   FLAG <section> <seed> <reason>   counted but flagged with <reason>
//   NOTBRAIN                   failed: returned as a failed entry ("no brain tissue")
//   anything else              damaged: the processor throws geneatlas::Error
#include <chrono>
#include <map>

#include "geneatlas/pipeline/ingest.h"
#include "store/store_fakes.h"

namespace geneatlas::test {

// The processor; `delay` is slept per image to make runs long enough to interrupt.
pipeline::ImageProcessor fake_processor(std::map<int, int> level0_quads_by_section,
                                        std::chrono::milliseconds delay = std::chrono::milliseconds(0));

}  // namespace geneatlas::test
