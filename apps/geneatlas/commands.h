#pragma once
// Each subcommand lives in its own cmd_*.cpp file and registers itself here, so adding a
// command touches no shared file. A command's callback only parses arguments and calls
// library code.
#include <functional>
#include <vector>

#include <CLI/CLI.hpp>

namespace geneatlas::cli {

using AddCommand = std::function<void(CLI::App&)>;

struct CommandEntry {
  int order;  // position in --help: lower first
  AddCommand add;
};

std::vector<CommandEntry>& command_registry();

// Put `static CommandRegistrar registrar{order, add_x_command};` in a command's file.
struct CommandRegistrar {
  CommandRegistrar(int order, AddCommand add) { command_registry().push_back({order, std::move(add)}); }
};

}  // namespace geneatlas::cli
