// `serve`: the HTTP API and the web page over an atlas set (and, with --db, a database).
#include <malloc.h>
#include <pthread.h>

#include <csignal>
#include <iostream>
#include <string>
#include <thread>

#include "commands.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/core/error.h"
#include "geneatlas/server/http_server.h"
#include "geneatlas/server/open_database.h"

namespace geneatlas::cli {

namespace {

void add_serve_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("serve", "Serve the web page and the JSON API (docs/http_api.md)");
  static std::string db, atlas_path;
  static server::ServerOptions options;
  cmd->add_option("--db", db, "Expression database (from `geneatlas ingest` or `geneatlas demo`)");
  cmd->add_option("--atlas", atlas_path, "Atlas file or folder, without --db (default: the embedded atlas set)");
  cmd->add_option("--host", options.host, "Address to listen on")->capture_default_str();
  cmd->add_option("--port", options.port, "Port (0: any free port)")->check(CLI::Range(0, 65535))->capture_default_str();
  cmd->add_option("--token", options.token, "Secret that allows saving corrected fits (default: read-only)");
  cmd->add_option("--threads", options.threads, "Request threads")->check(CLI::Range(1, 256))->capture_default_str();
  cmd->add_option("--request-timeout", options.request_timeout_s,
                  "Seconds a connection has to send a whole request (else 408)")
      ->check(number_in(0.1, 3600))
      ->capture_default_str();
  cmd->add_option("--max-connections-per-address", options.max_connections_per_address,
                  "Connections one client address may hold at once (more get 503)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--max-connections", options.max_connections, "Connections held at once (more get 503)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->callback([] {
    // glibc gives each request thread its own malloc arena, each keeping the freed copies
    // of the large answers it sent (a level-4 mesh is ~10 MB): on the small demo database
    // RSS rose to 590 MB and wandered; with 2 arenas it stays at 186 MB, at the same speed
    // (docs/http_api.md). The caches themselves are bounded (152 MB with one arena).
    mallopt(M_ARENA_MAX, 2);
    if (!db.empty() && !atlas_path.empty()) throw Error("serve: give --db or --atlas, not both (a database has its own atlas)");
    server::OpenedDatabase data;
    if (db.empty()) data.sections = atlas::atlas_set_or_default(atlas_path);
    else data = server::open_database(db);
    // SIGINT and SIGTERM are taken by one thread (every other thread, the server's
    // connection and request threads included, starts with them blocked, so they are
    // blocked before the server starts any), which stops the server outside signal context.
    sigset_t stop_signals;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGINT);
    sigaddset(&stop_signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
    server::Server server(std::move(data.sections), options, data.backend);
    const int port = server.bind();
    std::thread stopper([&] {
      int signal = 0;
      sigwait(&stop_signals, &signal);
      server.stop();
    });
    std::cerr << "geneatlas: serving on http://" << options.host << ':' << port << "/ ("
              << (db.empty() ? "atlas only" : db) << ", "
              << (options.token.empty() ? "read-only" : "saving allowed with the token") << "); Ctrl-C stops\n";
    server.run();
    stopper.join();
  });
}

const CommandRegistrar serve_registrar{60, add_serve_command};

}  // namespace
}  // namespace geneatlas::cli
