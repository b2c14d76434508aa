// `phantom` and `phantom library`: synthetic ISH section images with ground truth.
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>

#include <fmt/format.h>

#include "commands.h"
#include "geneatlas/atlas/atlas.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/large_buffers.h"
#include "geneatlas/phantom/phantom.h"

namespace geneatlas::cli {

namespace {

struct PhantomArguments {
  int section = 6;
  std::string atlas_file;
  phantom::PhantomOptions options;
  std::string artefacts = "illumination,dust";
  bool bad = false;
  std::string ccf_dir;  // CCFv3 annotation + ontology: the tint follows its structures
};

// The section from --atlas (a file of one atlas is used whatever its number) or the
// embedded default set.
atlas::Atlas section_atlas(const PhantomArguments& args) {
  if (args.atlas_file.empty()) return atlas::default_section(args.section);
  std::vector<atlas::Atlas> set = atlas::load_atlas_set(args.atlas_file);
  if (set.size() == 1) return set.front();
  for (atlas::Atlas& a : set)
    if (a.section == args.section) return a;
  throw Error(fmt::format("'{}' has no section {}", args.atlas_file, args.section));
}

phantom::PhantomGenerator make_generator(const PhantomArguments& args) {
  atlas::Atlas a = section_atlas(args);
  if (args.ccf_dir.empty()) return phantom::PhantomGenerator(std::move(a));
  std::optional<phantom::StructureSlice> slice = phantom::StructureSource(args.ccf_dir).slice_for(a);
  if (!slice) throw Error(fmt::format("atlas '{}' does not name the CCF plane it was built from", a.name));
  return phantom::PhantomGenerator(std::move(a), 5, std::move(slice));
}

void add_common_options(CLI::App* cmd, PhantomArguments& args) {
  cmd->add_option("--ccf", args.ccf_dir,
                  "Folder with the CCFv3 annotation_25.nrrd and structures.json: the tissue's tint follows its structures");
  cmd->add_option("--anatomy-contrast", args.options.anatomy_contrast,
                  "Visibility of the anatomy in the tint (0 none, 1 as measured; default: drawn per slide with --ccf, else 0)")
      ->check(CLI::Range(0.0, 5.0));
  cmd->add_option("--section", args.section, "Atlas section number (default set: sagittal 1..11, coronal 101..125)");
  cmd->add_option("--atlas", args.atlas_file, "Atlas JSON file or folder (default: the embedded set)");
  cmd->add_option("--pixel-size", args.options.pixel_size_um, "Pixel size in µm")->check(number_in(0.5, image::kMaxPixelSizeUm));
  cmd->add_option("--min-width", args.options.min_width_px, "Minimum image width in pixels")->check(CLI::Range(16, 50000));
  cmd->add_option("--min-height", args.options.min_height_px, "Minimum image height in pixels")->check(CLI::Range(16, 50000));
  cmd->add_option("--density", args.options.cell_density_per_mm2, "Cell density per mm²")->check(CLI::Range(1.0, 100000.0));
  cmd->add_option("--max-rotation", args.options.deformation.max_rotation_deg, "Largest rotation in degrees")->check(CLI::Range(0.0, 180.0));
  cmd->add_option("--max-warp", args.options.deformation.max_warp_fraction,
                  "Largest warp displacement as a fraction of the brain's length")->check(CLI::Range(0.0, 0.2));
}

void add_phantom_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("phantom", "Make a synthetic ISH section image with its ground truth");
  static PhantomArguments args;
  static std::string out, truth, mask, crop;
  add_common_options(cmd, args);
  cmd->add_option("--gene-seed", args.options.gene_seed, "Seed of the gene (its expression programmes)");
  cmd->add_option("--seed", args.options.seed, "Seed of the mouse, slide and artefacts");
  cmd->add_option("--out", out, "Image file (.png, .jpg or .tif)");
  cmd->add_option("--truth", truth, "Truth JSON file (docs/phantoms.md)");
  cmd->add_option("--mask", mask, "Also write the true tissue mask (PNG)");
  cmd->add_option("--artefacts", args.artefacts,
                  "none, all, random, or a comma list of illumination,dust,stains,bubbles,tear,missing")
      ->capture_default_str();
  cmd->add_flag("--bad", args.bad, "A deliberately bad image: heavy contamination, half the brain missing");
  cmd->add_option("--crop", crop,
                  "Only the field around a region, REGION:WIDTHxHEIGHT (e.g. HPF:700x470): mostly tissue, little or no glass");

  auto* library = cmd->add_subcommand("library", "Write a gene library: N phantom genes of one section and manifest.csv");
  static PhantomArguments library_args;
  static phantom::LibraryOptions library_options;
  static std::string directory, library_artefacts;
  add_common_options(library, library_args);
  library->add_option("--genes", library_options.genes, "Number of genes")->check(CLI::Range(1, 100000));
  library->add_option("--first-gene-seed", library_options.first_gene_seed, "Gene seed of the first gene");
  library->add_option("--first-seed", library_options.first_seed, "Seed of the first image (one mouse per image)");
  library->add_option("--artefacts", library_artefacts, "Artefact list for every image (default: random per image)");
  library->add_option("--format", library_options.image_extension, "Image file extension")
      ->check(CLI::IsMember({".png", ".jpg", ".tif"}))->capture_default_str();
  library->add_option("--out", directory, "Output folder")->required();
  library->callback([] {
    keep_large_buffers_in_the_heap();
    if (!library_artefacts.empty()) library_options.artefacts = library_artefacts;
    const phantom::PhantomGenerator generator = make_generator(library_args);
    const auto manifest = phantom::write_library(generator, library_args.options, library_options, directory);
    std::cerr << "wrote " << library_options.genes << " phantoms and " << manifest.string() << '\n';
  });

  cmd->callback([library] {
    if (library->parsed()) return;  // its own callback ran
    keep_large_buffers_in_the_heap();
    if (out.empty() || truth.empty()) throw CLI::ValidationError("phantom", "--out and --truth are required");
    args.options.artefacts = phantom::Artefacts::parse(args.artefacts, args.options.seed);
    args.options.artefacts.bad = args.options.artefacts.bad || args.bad;
    const phantom::PhantomGenerator generator = make_generator(args);
    phantom::Phantom result = generator.generate(args.options);
    if (!crop.empty()) {
      const auto colon = crop.rfind(':');
      int w = 0, h = 0;
      char x = 0;
      if (colon == std::string::npos || std::sscanf(crop.c_str() + colon + 1, "%d%c%d", &w, &x, &h) != 3 || x != 'x')
        throw CLI::ValidationError("--crop", fmt::format("'{}' is not REGION:WIDTHxHEIGHT", crop));
      result = phantom::crop_phantom(result, phantom::region_crop_rect(result, crop.substr(0, colon), cv::Size(w, h)));
    }
    phantom::write_phantom(result, out, truth, mask.empty() ? std::nullopt : std::optional<std::filesystem::path>(mask));
    std::cerr << "wrote " << out << " (" << result.image.cols << " x " << result.image.rows << " px, "
              << result.truth.cells.size() << " cells) and " << truth << '\n';
  });
}

const CommandRegistrar phantom_registrar{40, add_phantom_command};

}  // namespace
}  // namespace geneatlas::cli
