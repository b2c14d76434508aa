#pragma once
// A server on a free loopback port for the HTTP tests, and a raw TCP client that sends
// and reads bytes exactly as given (hostile requests, slow clients).
#include <memory>
#include <string>
#include <string_view>
#include <thread>

// Before httplib.h: it brings <resolv.h>, whose _res macro breaks Eigen's headers.
#include "geneatlas/server/http_server.h"

#include <httplib.h>

namespace geneatlas::test {

// A server over the test atlas (test_atlas.h) on a free port, serving from its own thread
// until destroyed.
class RunningServer {
 public:
  explicit RunningServer(server::ServerOptions options, std::shared_ptr<server::ExpressionBackend> backend = nullptr);
  ~RunningServer();
  RunningServer(const RunningServer&) = delete;
  RunningServer& operator=(const RunningServer&) = delete;
  // A client of the server that sends paths exactly as written (no URL encoding).
  httplib::Client client() const;
  int port() const { return port_; }

 private:
  std::unique_ptr<server::Server> server_;
  std::thread thread_;
  int port_ = 0;
};

// A raw TCP connection to 127.0.0.1:port from `source`: every 127.x.y.z address reaches
// this machine, so one test can be several client addresses.
class RawClient {
 public:
  RawClient(int port, const char* source = "127.0.0.1");
  ~RawClient();
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;

  void send(std::string_view bytes) const;
  // What the server sends until it closes the connection or `seconds` pass.
  std::string receive(double seconds) const;

 private:
  int fd_ = -1;
};

// The status of a raw answer ("HTTP/1.1 408 ..." -> 408); 0 when nothing came.
int status_of(const std::string& response);
// The body of a raw answer.
std::string body_of_raw(const std::string& response);

}  // namespace geneatlas::test
