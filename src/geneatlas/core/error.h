#pragma once
// The one exception type of geneatlas, thrown at file, parser, database and HTTP
// boundaries. Its message names the input and what was wrong with it, so a caller can
// print it to a user as it is.
#include <stdexcept>
#include <string>

namespace geneatlas {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Internal invariant check: a failure is a bug in geneatlas, not bad input.
[[noreturn]] void assertion_failed(const char* condition, const char* file, int line,
                                   const std::string& message);

}  // namespace geneatlas

#define GENEATLAS_ASSERT(condition, message)                                             \
  do {                                                                                  \
    if (!(condition)) ::geneatlas::assertion_failed(#condition, __FILE__, __LINE__, (message)); \
  } while (false)
