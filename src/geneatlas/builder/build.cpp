#include "geneatlas/builder/build.h"

#include <cmath>
#include <optional>
#include <set>

#include <fmt/format.h>

#include "geneatlas/builder/labels.h"
#include "geneatlas/core/error.h"

namespace geneatlas::builder {
namespace {

double round_to(double v, double step) { return std::round(v / step) * step; }

BuildResult build_variant(const cv::Mat& cleaned, const cv::Mat& labels, const std::vector<atlas::Region>& regions,
                          const BuildOptions& options, double min_chain_um, double corner_angle_deg) {
  BoundaryNetwork network = trace_boundaries(cleaned, options.pixel_um);
  simplify_network(network, min_chain_um, options.corner_window_um, corner_angle_deg);

  // Coarsest tolerance ladder step that fits the quad budget.
  MeshOptions mesh_options = options.mesh;
  MeshResult meshed;
  for (int attempt = 0;; ++attempt) {
    meshed = build_quad_mesh(network, cleaned, mesh_options);
    if (meshed.mesh.num_quads() <= options.max_quads) break;
    if (attempt == 120)
      throw Error(fmt::format("cannot mesh the label image in {} quads (got {})", options.max_quads, meshed.mesh.num_quads()));
    mesh_options.tolerance_um *= 1.05;
    mesh_options.max_segment_um *= 1.05;
  }
  mesh::QuadMesh m0 = meshed.mesh;
  const mesh::QuadMesh unfitted = m0;
  fit_crease_curves(m0, network, options.fit);
  smooth_interior(m0, options.fit.interior_smoothing_rounds);
  for (double& v : m0.vertices.reshaped()) v = round_to(v, 0.01);
  // Where a fitted curve makes a quad invert at a finer level, fall back to the traced
  // positions around it.
  const subdiv::Hierarchy check(m0, options.check_level);
  int inverted = 0;
  for (int round = 0; round < 5; ++round) {
    const std::vector<int> bad = quads_inverted_below(check, m0.vertices, options.check_level);
    inverted = static_cast<int>(bad.size());
    if (bad.empty()) break;
    if (round == 4) break;
    for (int q : bad)
      for (int v : m0.quads[q]) m0.vertices.row(v) = unfitted.vertices.row(v);
    smooth_interior(m0, options.fit.interior_smoothing_rounds);
    for (double& v : m0.vertices.reshaped()) v = round_to(v, 0.01);
  }

  BuildResult result;
  atlas::Atlas& a = result.atlas;
  a.mesh = std::move(m0);
  std::set<int> used(a.mesh.quad_regions.begin(), a.mesh.quad_regions.end());
  for (const atlas::Region& r : regions)
    if (used.count(r.id)) a.regions.push_back(r);
  atlas::validate(a);
  result.target = labels;
  result.quality = measure_quality(a, labels, options.pixel_um);
  result.quality.inverted_quads = inverted;
  a.metadata["build"] = {{"pixel_um", options.pixel_um},
                         {"max_quads", options.max_quads},
                         {"tolerance_um", round_to(mesh_options.tolerance_um, 0.01)},
                         {"min_piece_px", options.min_piece_px},
                         {"min_chain_um", min_chain_um},
                         {"corner_angle_deg", corner_angle_deg},
                         {"pair_deviation_deg", options.mesh.max_pair_deviation_deg},
                         {"crease_vertices", a.mesh.crease_vertices.size()}};
  a.metadata["quality"] = to_json(result.quality);
  return result;
}

}  // namespace

BuildResult build_atlas(const cv::Mat& labels, const std::vector<atlas::Region>& regions, const BuildOptions& options) {
  if (labels.empty() || labels.type() != CV_32S) throw Error("label image is empty or not a 32-bit integer image");
  std::set<int> present;
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c)
      if (labels.at<int>(r, c) != 0) present.insert(labels.at<int>(r, c));
  if (present.empty()) throw Error("label image is empty: every pixel is outside (0)");
  for (int v : present)
    if (std::none_of(regions.begin(), regions.end(), [v](const atlas::Region& r) { return r.id == v; }))
      throw Error(fmt::format("label image has label {} that the region table lacks", v));
  if (present.size() < 2)
    throw Error(fmt::format("label image has only one region ({}): an atlas needs at least two", *present.begin()));

  const cv::Mat cleaned = clean_labels(labels, options.min_piece_px);
  // Network simplifications and pairings to try, the given one first; the first result
  // that meets the quality goals wins, else the best valid one.
  struct Variant { double min_chain_um, corner_angle_deg, pair_deviation_deg; };
  std::vector<Variant> variants{{options.min_chain_um, options.corner_angle_deg, options.mesh.max_pair_deviation_deg}};
  if (options.try_variants) {
    const double chain = options.min_chain_um, angle = options.corner_angle_deg, pairing = options.mesh.max_pair_deviation_deg;
    variants.insert(variants.end(), {{0.6 * chain, angle, pairing}, {1.6 * chain, angle, pairing}, {chain, 180, pairing},
                                     {chain, angle, 40}, {0.6 * chain, 180, pairing}});
  }
  std::optional<BuildResult> best;
  std::string failure;
  auto score = [](const Quality& q) { return std::min(q.min_dice_large, 0.85) + q.mean_dice - (q.inverted_quads > 0 ? 10 : 0); };
  for (const Variant& v : variants) {
    try {
      BuildOptions variant_options = options;
      variant_options.mesh.max_pair_deviation_deg = v.pair_deviation_deg;
      BuildResult candidate = build_variant(cleaned, labels, regions, variant_options, v.min_chain_um, v.corner_angle_deg);
      if (!best || score(candidate.quality) > score(best->quality)) best = std::move(candidate);
      if (best->quality.inverted_quads == 0 && best->quality.mean_dice >= 0.95 && best->quality.min_dice_large >= 0.85) break;
    } catch (const Error& e) {
      failure = e.what();
    }
  }
  if (!best) throw Error(failure);
  return std::move(*best);
}


Grouping make_grouping(const Ontology& ontology, const std::vector<std::string>& acronyms) {
  const std::vector<std::string>& names = acronyms.empty() ? default_groups() : acronyms;
  std::vector<atlas::Region> regions;
  std::vector<std::int64_t> ids;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const Structure& s = ontology.by_acronym(names[i]);
    atlas::Region region;
    region.id = static_cast<int>(i) + 1;
    region.name = s.name;
    region.acronym = s.acronym;
    region.color = s.color;
    region.ontology_id = s.id;
    for (const Structure* covered : ontology.subtree(s.id)) region.covers.push_back({covered->id, covered->acronym, covered->name});
    regions.push_back(std::move(region));
    ids.push_back(s.id);
  }
  return {std::move(regions), GroupMap(ontology, ids)};
}

cv::Mat region_labels(const cv::Mat& ontology_ids, const Grouping& grouping) {
  return merge_unassigned(roll_up(ontology_ids, grouping.map));
}

BuildResult build_atlas_from_ontology(const cv::Mat& ontology_ids, const Ontology& ontology,
                                      const std::vector<std::string>& acronyms, const BuildOptions& options) {
  const Grouping grouping = make_grouping(ontology, acronyms);
  BuildResult result = build_atlas(region_labels(ontology_ids, grouping), grouping.regions, options);
  nlohmann::json groups = nlohmann::json::array();
  for (const auto& r : grouping.regions) groups.push_back(r.acronym);
  result.atlas.metadata["groups"] = groups;
  result.atlas.metadata["thin_structures"] =
      "merged into the nearest grey-matter region (Euclidean nearest-label propagation)";
  return result;
}

}  // namespace geneatlas::builder
