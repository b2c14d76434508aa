#include "geneatlas/builder/build.h"

#include <cmath>
#include <optional>
#include <set>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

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
  // Where a fitted curve makes a quad cross itself, or invert at a finer level, fall back
  // to the traced positions around it.
  std::optional<subdiv::Hierarchy> check(std::in_place, m0, options.check_level);
  std::vector<int> bad = bad_quads_below(*check, m0.vertices, options.check_level);
  // Repairs, each kept only when it leaves fewer bad quads: (0) the traced (unfitted)
  // positions around the bad quads; (1) their crease vertices that are only sharp corners
  // (two crease edges) become smooth crease points, since a sharp corner whose fan holds
  // the wrong number of quads for its angle folds under the corner rule; (2, 3) evened-out
  // fans at their crease vertices.
  for (int round = 0; round < 4 && !bad.empty(); ++round) {
    mesh::QuadMesh candidate = m0;
    std::vector<int> corners;
    for (int q : bad)
      for (int v : candidate.quads[q]) {
        if (round == 0) candidate.vertices.row(v) = unfitted.vertices.row(v);
        if (std::binary_search(candidate.crease_vertices.begin(), candidate.crease_vertices.end(), v)) corners.push_back(v);
      }
    std::optional<subdiv::Hierarchy> candidate_check;
    if (round == 0) {
      smooth_interior(candidate, options.fit.interior_smoothing_rounds);
    } else if (round == 1) {
      std::vector<int> crease_count(candidate.num_vertices(), 0);
      for (const auto& e : candidate.crease_edges) ++crease_count[e[0]], ++crease_count[e[1]];
      std::erase_if(candidate.crease_vertices, [&](int v) {
        return crease_count[v] == 2 && std::find(corners.begin(), corners.end(), v) != corners.end();
      });
      candidate_check.emplace(candidate, options.check_level);
    } else {
      even_out_corner_fans(candidate, corners);
    }
    for (double& v : candidate.vertices.reshaped()) v = round_to(v, 0.01);
    std::vector<int> still_bad = bad_quads_below(candidate_check ? *candidate_check : *check, candidate.vertices, options.check_level);
    if (still_bad.size() < bad.size()) {
      m0 = std::move(candidate);
      bad = std::move(still_bad);
      if (candidate_check) check.emplace(std::move(*candidate_check));
    }
  }
  const int inverted = static_cast<int>(bad.size());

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


Grouping make_grouping(const Ontology& ontology, const std::vector<std::string>& acronyms,
                       const std::vector<std::string>& wide_only, int min_width_px) {
  std::vector<std::string> names = acronyms.empty() ? default_groups() : acronyms;
  names.insert(names.end(), wide_only.begin(), wide_only.end());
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
  std::vector<int> wide_ids;
  for (std::size_t i = names.size() - wide_only.size(); i < names.size(); ++i) wide_ids.push_back(static_cast<int>(i) + 1);
  return {std::move(regions), GroupMap(ontology, ids), std::move(wide_ids), min_width_px};
}

cv::Mat region_labels(const cv::Mat& ontology_ids, const Grouping& grouping) {
  cv::Mat rolled = roll_up(ontology_ids, grouping.map);
  for (int id : grouping.wide_only) {
    // Keep only the parts a disc of min_width_px fits in (morphological opening).
    const cv::Mat mask = rolled == id;
    cv::Mat wide;
    const int d = std::max(1, grouping.min_width_px);
    cv::morphologyEx(mask, wide, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {d, d}));
    rolled.setTo(-1, mask & ~wide);
  }
  return merge_unassigned(rolled);
}

BuildResult build_atlas_from_ontology(const cv::Mat& ontology_ids, const Grouping& grouping, const BuildOptions& options) {
  BuildResult result = build_atlas(region_labels(ontology_ids, grouping), grouping.regions, options);
  nlohmann::json groups = nlohmann::json::array();
  nlohmann::json wide = nlohmann::json::array();
  for (const auto& r : grouping.regions)
    (std::count(grouping.wide_only.begin(), grouping.wide_only.end(), r.id) ? wide : groups).push_back(r.acronym);
  result.atlas.metadata["groups"] = groups;
  result.atlas.metadata["wide_only_groups"] = wide;
  result.atlas.metadata["wide_only_min_width_px"] = grouping.min_width_px;
  result.atlas.metadata["thin_structures"] = fmt::format(
      "structures in no group (and the thin parts, < {} px wide, of the wide-only groups) merged into the nearest "
      "region (Euclidean nearest-label propagation)", grouping.min_width_px);
  return result;
}

}  // namespace geneatlas::builder
