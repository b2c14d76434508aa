#include "geneatlas/core/error.h"

#include <cstdio>
#include <cstdlib>

namespace geneatlas {

void assertion_failed(const char* condition, const char* file, int line,
                      const std::string& message) {
  std::fprintf(stderr, "geneatlas internal error at %s:%d: %s (%s)\n", file, line,
               message.c_str(), condition);
  std::abort();
}

}  // namespace geneatlas
