#pragma once
// `geneatlas serve`: the JSON API (docs/http_api.md) and the embedded page over HTTP.
//
// Read-only unless a token is given at start-up; writes then need the header
// "Authorization: Bearer TOKEN" (compared in constant time). Connections wait in a
// ConnectionGate until their request has arrived whole, then a thread pool answers it;
// every error is a 4xx/5xx with the body {"error": "..."}: 4xx for the client's fault, 5xx
// for the server's own (a damaged database included).
#include <memory>
#include <string>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/server/expression_backend.h"

namespace geneatlas::server {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;                        // 0: any free port (see Server::port())
  std::string token;                      // empty: read-only
  int threads = 8;                        // request threads
  std::size_t max_body_bytes = 1 << 20;   // larger bodies get 413
  // Connections (connection_gate.h): a request must arrive whole within request_timeout_s
  // (else 408); a kept-alive connection may idle keep_alive_timeout_s; one client address
  // may hold max_connections_per_address connections, all together max_connections (503).
  double request_timeout_s = 10;
  double keep_alive_timeout_s = 5;
  int max_connections_per_address = 32;
  int max_connections = 256;
  int max_level = 5;                      // finest level paintable and of expression maps
  int max_mesh_quads = 300000;            // the mesh endpoints serve levels up to this size
  int max_concurrent_queries = 4;         // more at once get 503 with a retry hint
  int max_top = 1000;
};

class Server {
 public:
  // `backend` answers genes, images and queries; without one (nullptr) those endpoints
  // answer 503. Throws geneatlas::Error when there are no sections or an atlas is invalid.
  Server(std::vector<atlas::Atlas> sections, ServerOptions options,
         std::shared_ptr<ExpressionBackend> backend = nullptr);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds the socket; throws geneatlas::Error naming host and port when it cannot (the
  // port is in use, by another server too: the socket does not share it, SO_REUSEPORT).
  // Returns the bound port (options.port, or the one picked when it was 0).
  int bind();
  // Serves until stop(); call bind() first.
  void run();
  void stop();
  int port() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Constant-time equality of two secrets: the time depends only on their lengths.
bool secrets_equal(std::string_view a, std::string_view b);

}  // namespace geneatlas::server
