#include "geneatlas/core/large_buffers.h"

#include <malloc.h>

namespace geneatlas {

void keep_large_buffers_in_the_heap() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 2'000'000'000);
}

}  // namespace geneatlas
