#pragma once
// Connections in front of cpp-httplib. Debian 12's cpp-httplib (0.11) gives each connection
// a pool thread for its whole life and times out single reads only, so 40 clients sending
// one header line a second held every thread and nobody else was answered. Here:
// - an accepted connection waits in one epoll thread, not a pool thread, until its whole
//   request (head and body) has arrived, within ConnectionLimits::request_timeout_s;
//   a late request gets 408, a head over kMaxRequestHeadBytes 431 (414 for a request line
//   over kMaxRequestLineBytes), a malformed Content-Length 400, a body over the limit 413,
//   a chunked body 411, each at once and the connection closed;
// - a complete request goes to the worker pool, which lets cpp-httplib parse and answer
//   it from the bytes already received; a keep-alive connection then waits in the epoll
//   thread again for its next request (keep_alive_timeout_s);
// - each client address may hold max_connections_per_address connections and all
//   together max_connections: more get 503 and are closed.
// So a slow client costs a buffer and a socket, never a worker.
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

namespace httplib {
class Stream;
}

namespace geneatlas::server {

inline constexpr std::size_t kMaxRequestLineBytes = 8192;  // cpp-httplib's URI limit
inline constexpr std::size_t kMaxRequestHeadBytes = 16384;

struct ConnectionLimits {
  double request_timeout_s = 10;     // from a connection's first byte (or its previous answer) to a whole request
  double keep_alive_timeout_s = 5;   // idle time before the next request of a connection
  double write_timeout_s = 30;       // an answer the client does not read is given up
  int max_requests_per_connection = 100;
  int max_connections_per_address = 32;
  int max_connections = 256;
  std::size_t max_body_bytes = 1 << 20;
  int worker_threads = 8;
};

// What the bytes a connection has sent so far hold.
struct RequestCheck {
  enum class Verdict { incomplete, complete, refused } verdict = Verdict::incomplete;
  bool head_complete = false;
  std::size_t length = 0;  // head_complete: bytes of the head and the body
  bool close = false;      // the client asked to close after the answer (Connection: close)
  bool expects_continue = false;  // Expect: 100-continue
  int status = 0;          // refused: the status to answer
  std::string reason;      // refused: why, for the {"error": ...} body
};

// Checks the head of the first request in `received` (request line, headers, the blank
// line, Content-Length). A pure function of the bytes.
RequestCheck check_request(std::string_view received, std::size_t max_body_bytes);

class ConnectionGate {
 public:
  // Answers one complete request from `stream` (its bytes are all buffered). Returns false
  // when the connection must close; sets `closed` when the client asked it to.
  using Serve = std::function<bool(httplib::Stream& stream, bool last_request, bool& closed)>;

  ConnectionGate(ConnectionLimits limits, Serve serve);
  ~ConnectionGate();  // stop()
  ConnectionGate(const ConnectionGate&) = delete;
  ConnectionGate& operator=(const ConnectionGate&) = delete;

  // Takes over an accepted socket (from the accept thread; never blocks).
  void admit(int socket);
  // Closes every waiting connection and waits for the requests in progress.
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace geneatlas::server
