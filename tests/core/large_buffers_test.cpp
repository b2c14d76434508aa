#include "geneatlas/core/large_buffers.h"

#include <malloc.h>

#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>

namespace geneatlas {
namespace {

// Called through volatile pointers, so that the compiler cannot elide the allocation.
void* (*volatile allocate)(std::size_t) = std::malloc;
void (*volatile release)(void*) = std::free;

// Bytes glibc holds in mmapped chunks while one block of `bytes` is allocated.
std::size_t mmapped_while_holding(std::size_t bytes) {
  void* block = allocate(bytes);
  std::memset(block, 1, bytes);
  const std::size_t mmapped = mallinfo2().hblkhd;
  release(block);
  return mmapped;
}

// A 64 MB block (above glibc's largest automatic mmap threshold, 32 MB) is mmapped by
// default and comes from the heap once the settings are made, and stays there when freed.
TEST(LargeBuffers, AreServedFromTheHeapAndKeptThere) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator replaces glibc's malloc (the settings do not apply)";
#endif
  constexpr std::size_t kBlock = 64u << 20;
  EXPECT_GE(mmapped_while_holding(kBlock), kBlock);
  keep_large_buffers_in_the_heap();
  EXPECT_LT(mmapped_while_holding(kBlock), kBlock);
  const std::size_t heap_after_free = mallinfo2().arena;
  EXPECT_GE(heap_after_free, kBlock) << "the freed block was given back";
}

}  // namespace
}  // namespace geneatlas
