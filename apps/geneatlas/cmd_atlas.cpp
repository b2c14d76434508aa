// `atlas build` and `atlas report`: subdivision atlases from label volumes or images
// (docs/atlas.md).
#include <cmath>
#include <iostream>
#include <optional>
#include <string>
#include <tuple>
#include <utility>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "commands.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/builder/build.h"
#include "geneatlas/builder/nrrd.h"
#include "geneatlas/core/error.h"

namespace geneatlas::cli {
namespace {

// --volume and --ontology, which `atlas build` and `atlas report` both take.
struct VolumeArgs {
  std::string volume, ontology;

  void add_to(CLI::App& cmd, const std::string& volume_help, const std::string& ontology_help) {
    cmd.add_option("--volume", volume, volume_help)->check(CLI::ExistingFile);
    cmd.add_option("--ontology", ontology, ontology_help)->check(CLI::ExistingFile);
  }

  // Throws when --volume comes without --ontology.
  void check() const {
    if (!volume.empty() && ontology.empty()) throw Error("--volume needs --ontology");
  }
};

struct VolumeInput {
  builder::LabelVolume volume;
  builder::Ontology ontology;
};

VolumeInput load_volume(const VolumeArgs& args) {
  return {builder::read_nrrd(args.volume), builder::Ontology::load(args.ontology)};
}

struct BuildArgs {
  VolumeArgs source;
  std::string label_image, out, name;
  std::vector<std::string> groups;
  std::vector<std::string> wide_only{"fiber tracts"};
  int min_width_px = 13;
  std::string plane;
  int x = -1, index = -1, section = 0, max_quads = 400;
};

// The volume plane that --plane/--index (or --x, the sagittal shorthand) name.
std::pair<atlas::Plane, int> volume_plane(const BuildArgs& args) {
  if (args.x >= 0) {
    if (args.index >= 0 || (!args.plane.empty() && args.plane != "sagittal"))
      throw Error("--x is the sagittal plane's index: give either --x or --plane with --index");
    return {atlas::Plane::sagittal, args.x};
  }
  if (args.plane.empty() || args.index < 0)
    throw Error("--volume needs --plane sagittal|coronal with --index INDEX (or --x INDEX for a sagittal plane)");
  return {atlas::parse_plane(args.plane), args.index};
}

cv::Mat read_label_png(const std::string& file) {
  cv::Mat image = cv::imread(file, cv::IMREAD_UNCHANGED);
  if (image.empty()) throw Error(fmt::format("cannot read label image {}", file));
  if (image.channels() != 1) throw Error(fmt::format("{}: a label image must have one channel (8 or 16 bit)", file));
  cv::Mat labels;
  image.convertTo(labels, CV_32S);
  return labels;
}

void add_build_command(CLI::App& atlas_cmd) {
  auto* cmd = atlas_cmd.add_subcommand("build", "Build an atlas section from a label volume plane or a label image");
  static BuildArgs args;
  args.source.add_to(*cmd, "Label volume (NRRD, ontology ids), e.g. annotation_25.nrrd", "Allen structures.json");
  cmd->add_option("--plane", args.plane, "Plane of the volume to cut: sagittal or coronal")
      ->check(CLI::IsMember({"sagittal", "coronal"}));
  cmd->add_option("--index", args.index, "Index of the plane along its normal axis (sagittal: first, coronal: second)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--x", args.x, "Sagittal plane: first-axis index of the volume (same as --plane sagittal --index X)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--label-image", args.label_image, "8/16-bit PNG of labels (ontology ids with --ontology, else region ids)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--section", args.section, "Section number stored in the atlas (default set: sagittal 1..11, coronal 101..)");
  cmd->add_option("--out", args.out, "Atlas JSON file to write")->required();
  cmd->add_option("--groups", args.groups, "Atlas regions as ontology acronyms (default: the 12 major divisions)")->delimiter(',');
  cmd->add_option("--wide-only", args.wide_only, "Thin groups kept as regions only where wide (default: fiber tracts; \"\" for none)")->delimiter(',');
  cmd->add_option("--min-width-px", args.min_width_px, "Width a wide-only group needs to stay a region (pixels)");
  cmd->add_option("--max-quads", args.max_quads, "Quad budget of M0")->check(CLI::Range(20, 100000));
  cmd->add_option("--name", args.name, "Atlas name");
  static builder::BuildOptions options;
  cmd->add_option("--min-piece-px", options.min_piece_px, "Islands smaller than this (pixels) join their neighbour");
  cmd->add_option("--min-chain-um", options.min_chain_um, "Boundary pieces shorter than this between junctions collapse");
  cmd->add_option("--corner-angle", options.corner_angle_deg, "Boundary turns sharper than this (degrees) become crease vertices");
  cmd->add_option("--min-angle", options.mesh.min_angle_deg, "Minimum triangle angle of the Delaunay refinement (0: none)");
  cmd->add_option("--pair-deviation", options.mesh.max_pair_deviation_deg, "Triangles pair into a quad whose corners stay within 90 +- this (degrees)");
  cmd->add_flag("!--single-variant", options.try_variants, "Build only the given network settings (faster)");
  cmd->add_option("--tolerance-um", options.mesh.tolerance_um, "Initial control-polygon tolerance (grows until the quad budget holds)");
  cmd->callback([] {
    options.max_quads = args.max_quads;
    std::erase(args.wide_only, std::string());
    builder::BuildResult result;
    nlohmann::json provenance;
    std::optional<std::pair<atlas::Plane, int>> plane;
    if (!args.source.volume.empty()) {
      args.source.check();
      plane = volume_plane(args);
      const auto [volume, ontology] = load_volume(args.source);
      const auto [which, index] = *plane;
      // The normal axis of the plane, and the in-plane one along the image's columns.
      const int normal_axis = which == atlas::Plane::sagittal ? 0 : 1, column_axis = which == atlas::Plane::sagittal ? 1 : 0;
      options.pixel_um = volume.spacing_um[column_axis];
      result = builder::build_atlas_from_ontology(builder::plane_slice(volume, which, index),
                                                  builder::make_grouping(ontology, args.groups, args.wide_only, args.min_width_px), options);
      const std::string axis = normal_axis == 0 ? "x" : "y";
      provenance = {{"volume", std::filesystem::path(args.source.volume).filename().string()},
                    {axis + "_index", index},
                    {axis + "_um", index * volume.spacing_um[normal_axis]},
                    {"image_rows", volume.sizes[2]},
                    {"image_cols", volume.sizes[column_axis]}};
    } else if (!args.label_image.empty()) {
      const cv::Mat labels = read_label_png(args.label_image);
      if (!args.source.ontology.empty()) {
        const builder::Ontology ontology = builder::Ontology::load(args.source.ontology);
        result = builder::build_atlas_from_ontology(labels, builder::make_grouping(ontology, args.groups, args.wide_only, args.min_width_px), options);
      } else {
        std::vector<atlas::Region> regions;
        double max_label = 0;
        cv::minMaxLoc(labels, nullptr, &max_label);
        for (int v = 1; v <= static_cast<int>(max_label); ++v)
          regions.push_back({v, fmt::format("region {}", v), fmt::format("R{}", v), "#808080", std::nullopt, {}});
        result = builder::build_atlas(labels, regions, options);
      }
      provenance = {{"label_image", std::filesystem::path(args.label_image).filename().string()}};
    } else {
      throw Error("give --volume NRRD --x INDEX or --label-image PNG");
    }
    atlas::Atlas& a = result.atlas;
    a.section = args.section;
    if (plane) std::tie(a.plane, a.plane_index) = *plane;
    a.name = args.name.empty() ? (args.section > 0 && plane
                                      ? fmt::format("CCFv3 {} section {}", atlas::plane_name(a.plane), args.section)
                                      : "atlas")
                               : args.name;
    a.metadata["source"] = provenance;
    if (!args.source.volume.empty()) {
      a.attribution =
          "Derived from the Allen Mouse Brain Common Coordinate Framework v3 (2017), Allen Institute for Brain "
          "Science (Wang et al., Cell 2020), used with attribution under the Allen Institute's terms of use.";
    }
    atlas::save_atlas(a, args.out);
    const auto& q = result.quality;
    std::cerr << fmt::format("wrote {}: {} regions, {} quads, mean Dice {:.3f}, min Dice {:.3f} ({}), curve distance {:.1f} um\n",
                             args.out, a.regions.size(), q.quads, q.mean_dice, q.min_dice, q.worst_region, q.mean_curve_um);
    if (q.inverted_quads > 0)
      std::cerr << fmt::format("warning: {} M0 quads have a descendant that inverts by level 6\n", q.inverted_quads);
  });
}

struct ReportArgs {
  VolumeArgs source;
  std::string atlas;
  bool json = false;
};

// The figures of one section: recomputed against the volume when one is given, else
// those recorded in the atlas file when it was built.
nlohmann::json section_figures(const atlas::Atlas& a, const VolumeInput* input) {
  nlohmann::json quality = a.metadata.value("quality", nlohmann::json::object());
  if (input) {
    if (a.plane == atlas::Plane::unknown || !a.plane_index)
      throw Error(fmt::format("atlas section {} records no source plane (plane, plane_index)", a.section));
    std::vector<std::string> groups;
    std::vector<std::string> wide;
    for (const auto& g : a.metadata.value("groups", nlohmann::json::array())) groups.push_back(g.get<std::string>());
    for (const auto& g : a.metadata.value("wide_only_groups", nlohmann::json::array())) wide.push_back(g.get<std::string>());
    const builder::Grouping grouping = builder::make_grouping(input->ontology, groups, wide, a.metadata.value("wide_only_min_width_px", 5));
    const cv::Mat target = builder::region_labels(builder::plane_slice(input->volume, a.plane, *a.plane_index), grouping);
    builder::Quality q = builder::measure_quality(a, target, input->volume.spacing_um[a.plane == atlas::Plane::sagittal ? 1 : 0]);
    q.inverted_quads = quality.value("inverted_quads_up_to_level_6", 0);
    quality = builder::to_json(q);
  }
  nlohmann::json row = quality;
  row.erase("regions");
  row["section"] = a.section;
  row["regions"] = a.regions.size();
  row["plane"] = atlas::plane_name(a.plane);
  if (a.plane_index) row["plane_index"] = *a.plane_index;
  return row;
}

// The atlas quality goals (docs/atlas.md), each met or missed with the sections and margins.
void print_goals(const nlohmann::json& rows) {
  struct Goal {
    const char* label;
    const char* key;
    double limit;
    bool at_least;  // value must be >= limit (else <=)
  };
  const Goal goals[] = {{"mean Dice >= 0.95", "mean_dice", 0.95, true},
                        {"min Dice of regions > 1% >= 0.85", "min_dice_large_regions", 0.85, true},
                        {"mean curve distance <= 25 um", "mean_curve_distance_um", 25.0, false},
                        {"quads <= 400", "quads", 400.0, false},
                        {"inverted quads up to level 6 = 0", "inverted_quads_up_to_level_6", 0.0, false}};
  std::cout << "goals:\n";
  for (const Goal& goal : goals) {
    std::string misses;
    for (const auto& r : rows) {
      const double value = r.value(goal.key, 0.0);
      const bool met = goal.at_least ? value >= goal.limit : value <= goal.limit;
      if (!met)
        misses += fmt::format("{}section {} ({:.3g}, by {:.3g})", misses.empty() ? "" : "; ", r.value("section", 0),
                              value, std::abs(value - goal.limit));
    }
    std::cout << fmt::format("  {:<36} {}\n", goal.label, misses.empty() ? "met in every section" : "MISSED in " + misses);
  }
}

void add_report_command(CLI::App& atlas_cmd) {
  auto* cmd = atlas_cmd.add_subcommand("report", "Quality table of an atlas set (default: the embedded CCFv3 sections)");
  static ReportArgs args;
  args.source.add_to(*cmd, "Recompute against this label volume (NRRD)", "Allen structures.json (with --volume)");
  cmd->add_option("--atlas", args.atlas, "Atlas file or folder (default: the embedded set)");
  cmd->add_flag("--json", args.json, "Print a JSON list of objects instead of a table");
  cmd->callback([] {
    std::optional<VolumeInput> input;
    if (!args.source.volume.empty()) {
      args.source.check();
      input = load_volume(args.source);
    }
    nlohmann::json rows = nlohmann::json::array();
    for (const atlas::Atlas& a : atlas::atlas_set_or_default(args.atlas))
      rows.push_back(section_figures(a, input ? &*input : nullptr));
    if (args.json) {
      std::cout << rows.dump(1) << '\n';
      return;
    }
    std::cout << fmt::format("{:>7} {:>8} {:>5} {:>7} {:>5} {:>9} {:>8} {:>10} {:>9} {:>9} {:>20} {:>8}\n", "section", "plane", "index",
                             "regions", "quads", "mean_dice", "min_dice", "worst", "dice>1%", "curve_um", "worst_curve(um)",
                             "inverted");
    for (const auto& r : rows)
      std::cout << fmt::format("{:>7} {:>8} {:>5} {:>7} {:>5} {:>9.3f} {:>8.3f} {:>10} {:>9.3f} {:>9.1f} {:>20} {:>8}\n",
                               r.value("section", 0), r.value("plane", ""),
                               r.contains("plane_index") ? std::to_string(r["plane_index"].get<int>()) : "-",
                               r.value("regions", 0), r.value("quads", 0),
                               r.value("mean_dice", 0.0), r.value("min_dice", 0.0), r.value("worst_region", ""),
                               r.value("min_dice_large_regions", 0.0), r.value("mean_curve_distance_um", 0.0),
                               fmt::format("{} ({:.1f})", r.value("worst_curve", ""), r.value("worst_curve_mean_distance_um", 0.0)),
                               r.value("inverted_quads_up_to_level_6", 0));
    print_goals(rows);
  });
}

void add_atlas_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("atlas", "Build atlases from label images; report their quality");
  cmd->require_subcommand(1);
  add_build_command(*cmd);
  add_report_command(*cmd);
}

const CommandRegistrar atlas_registrar{30, add_atlas_command};

}  // namespace
}  // namespace geneatlas::cli
