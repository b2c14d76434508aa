#pragma once
// Each subcommand lives in its own cmd_*.cpp file and registers itself here, so adding a
// command touches no shared file. A command's callback only parses arguments and calls
// library code.
#include <cmath>
#include <functional>
#include <string>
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

// A positive, finite number, e.g. a pixel size (CLI::PositiveNumber's message prints the
// whole range of a double).
inline CLI::Validator positive_number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        try {
          std::size_t used = 0;
          const double value = std::stod(text, &used);
          if (used == text.size() && value > 0 && std::isfinite(value)) return {};
        } catch (const std::exception&) {
        }
        return "'" + text + "' is not a positive number";
      },
      "POSITIVE");
}

}  // namespace geneatlas::cli
