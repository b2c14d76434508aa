// `subdivide` and `render`: the atlas mesh at a subdivision level, as JSON or a picture.
#include <iostream>
#include <string>

#include "commands.h"
#include "geneatlas/atlas/atlas.h"
#include "geneatlas/atlas/subdivided.h"
#include "geneatlas/viz/render.h"

namespace geneatlas::cli {

namespace {

void add_subdivide_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("subdivide", "Write the level-K mesh of an atlas in the atlas JSON format");
  static std::string input, output;
  static int levels = 1;
  static double max_memory_gb = subdiv::kMaxHierarchyBytes / 1e9;
  cmd->add_option("atlas", input, "Atlas JSON file (docs/formats.md)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--levels", levels, "Number of subdivision rounds K")->required()->check(CLI::Range(0, 7));
  cmd->add_option("--out", output, "Output JSON file (default: standard output)");
  cmd->add_option("--max-memory-gb", max_memory_gb,
                  "Refuse, before any work, a subdivision estimated to need more memory than this")
      ->check(number_in(0.001, 1e6))
      ->capture_default_str();
  cmd->callback([] {
    const atlas::Atlas refined = atlas::subdivided_atlas(atlas::load_atlas(input), levels,
                                                         static_cast<std::uint64_t>(max_memory_gb * 1e9));
    if (output.empty()) {
      std::cout << atlas::to_json(refined).dump() << '\n';
    } else {
      atlas::save_atlas(refined, output);
      std::cerr << "wrote level-" << levels << " mesh (" << refined.mesh.num_quads() << " quads, "
                << refined.mesh.num_vertices() << " vertices) to " << output << '\n';
    }
  });
}

void add_render_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "Draw an atlas at a subdivision level (PNG or SVG)");
  static std::string input, output;
  static viz::RenderOptions options;
  cmd->add_option("atlas", input, "Atlas JSON file")->required()->check(CLI::ExistingFile);
  cmd->add_option("--level", options.level, "Subdivision level to draw")->check(CLI::Range(0, 7));
  cmd->add_option("--out", output, "Picture file, .png or .svg")->required();
  cmd->add_option("--width", options.width_px, "Picture width in pixels")->check(CLI::Range(16, 20000));
  cmd->callback([] {
    viz::render_to_file(atlas::load_atlas(input), options, output);
    std::cerr << "wrote " << output << '\n';
  });
}

const CommandRegistrar subdivide_registrar{20, add_subdivide_command};
const CommandRegistrar render_registrar{21, add_render_command};

}  // namespace
}  // namespace geneatlas::cli
