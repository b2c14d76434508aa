#pragma once
// An error that an HTTP handler answers with `status` and the JSON body
// {"error": message}. Thrown by parameter validation; the server turns it into a response.
#include <string>

#include "geneatlas/core/error.h"

namespace geneatlas::server {

class HttpError : public Error {
 public:
  HttpError(int status, const std::string& message) : Error(message), status_(status) {}
  int status() const { return status_; }

 private:
  int status_;
};

inline HttpError bad_request(const std::string& message) { return {400, message}; }
inline HttpError not_found(const std::string& message) { return {404, message}; }

}  // namespace geneatlas::server
