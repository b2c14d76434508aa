#pragma once
// Each subcommand lives in its own file and registers itself on the top-level app.
// A command's callback parses nothing itself: it calls library code.
#include <CLI/CLI.hpp>

namespace geneatlas::cli {

void add_subdivide_command(CLI::App& app);
void add_render_command(CLI::App& app);

}  // namespace geneatlas::cli
