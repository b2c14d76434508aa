// geneatlas: a geometric database for gene expression images of the mouse brain.
#include <algorithm>
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "commands.h"
#include "geneatlas/core/error.h"

namespace geneatlas::cli {
std::vector<CommandEntry>& command_registry() {
  static std::vector<CommandEntry> registry;
  return registry;
}
}  // namespace geneatlas::cli

int main(int argc, char** argv) {
  CLI::App app{"geneatlas: a geometric database for gene expression images of the mouse brain"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "geneatlas 0.1.0");
  auto& registry = geneatlas::cli::command_registry();
  std::stable_sort(registry.begin(), registry.end(),
                   [](const auto& a, const auto& b) { return a.order < b.order; });
  for (const auto& entry : registry) entry.add(app);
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
