// `geneatlas serve` over the test atlas and the in-memory FakeBackend, for the browser
// test and for trying the page by hand without a database:
//   serve_fake [--port P] [--token T]     (port 0 picks a free one; prints the URL)
#include <cstdlib>
#include <iostream>
#include <string>

#include "geneatlas/server/http_server.h"
#include "server/fake_backend.h"
#include "server/test_atlas.h"

int main(int argc, char** argv) {
  geneatlas::server::ServerOptions options;
  options.port = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i];
    if (key == "--port") options.port = std::atoi(argv[i + 1]);
    else if (key == "--token") options.token = argv[i + 1];
    else {
      std::cerr << "usage: serve_fake [--port P] [--token T]\n";
      return 2;
    }
  }
  geneatlas::server::Server server(geneatlas::test::server_test_atlases(), options,
                                   std::make_shared<geneatlas::test::FakeBackend>());
  const int port = server.bind();
  std::cerr << "serving on http://" << options.host << ':' << port << "/" << std::endl;
  server.run();
  return 0;
}
