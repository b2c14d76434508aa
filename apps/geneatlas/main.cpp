// geneatlas: a geometric database for gene expression images of the mouse brain.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "commands.h"
#include "geneatlas/core/error.h"

int main(int argc, char** argv) {
  CLI::App app{"geneatlas: a geometric database for gene expression images of the mouse brain"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "geneatlas 0.1.0");
  geneatlas::cli::add_subdivide_command(app);
  geneatlas::cli::add_render_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const geneatlas::Error& e) {
    std::fprintf(stderr, "geneatlas: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "geneatlas: unexpected error: %s\n", e.what());
    return 2;
  }
  return 0;
}
