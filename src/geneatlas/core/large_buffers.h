#pragma once
// Process-wide malloc settings for work on large images, which a command that analyses,
// fits or draws section images calls once at its start (a library never changes them).
//
// glibc serves every allocation above its mmap threshold (at most 32 MB, adjusted as it
// goes) with a fresh mmap, and gives it back at free: a 4200 x 2900 px section's float
// planes are 49 MB each, so every image analysed faulted in and zeroed its buffers again,
// page by page, ~40% of the system time of an ingest. Raising the threshold to 1 GiB and
// the heap's trim threshold to 2 GB keeps freed buffers in the heap for the next image:
// an ingest of 6 section-6 phantoms spent 11.8 s processing instead of 15.0-15.5 s, the
// analysis 6.1 s instead of 9.4-9.9 s (docs/store.md). The cost: the heap keeps its peak
// size until the process ends (a worker rank's ~0.6 GB is that peak anyway).
namespace geneatlas {

void keep_large_buffers_in_the_heap();

}  // namespace geneatlas
