#pragma once
// Each subcommand lives in its own cmd_*.cpp file and registers itself here, so adding a
// command touches no shared file. A command's callback only parses arguments and calls
// library code.
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "geneatlas/image/decode.h"
#include "geneatlas/image/pixel_size.h"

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

// A number in [min, max] (CLI::PositiveNumber's message prints the whole range of a
// double, and CLI::Range's does not name the value).
inline CLI::Validator number_in(double min, double max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        try {
          std::size_t used = 0;
          const double value = std::stod(text, &used);
          if (used == text.size() && value >= min && value <= max) return {};
        } catch (const std::exception&) {
        }
        return fmt::format("'{}' is not a number in [{}, {}]", text, min, max);
      },
      fmt::format("[{}, {}]", min, max));
}

// --pixel-size UM, in the range the image analysis accepts.
inline CLI::Option* add_pixel_size_option(CLI::App* cmd, double& pixel_size_um, const std::string& help) {
  return cmd->add_option("--pixel-size", pixel_size_um, help)
      ->check(number_in(image::kMinPixelSizeUm, image::kMaxPixelSizeUm));
}

// --max-pixels N: the decoder's pixel count limit, checked from an image's header.
inline CLI::Option* add_max_pixels_option(CLI::App* cmd, image::DecodeLimits& limits) {
  return cmd
      ->add_option("--max-pixels", limits.max_pixels,
                   "Largest image accepted, in pixels (width x height), checked before decoding")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{2'000'000'000}))
      ->capture_default_str();
}

}  // namespace geneatlas::cli
