#include "geneatlas/pipeline/recount.h"

#include <cmath>

#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/core/file_input.h"
#include "geneatlas/fit/alignment.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/from_image.h"
#include "geneatlas/image/decode.h"
#include "geneatlas/store/hash.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::pipeline {

using store::Database;
using store::ImageRecord;
using store::ImageStatus;
using store::kFineLevel;
using store::sha256_hex;

Positions fit_vertices(const nlohmann::json& fit, const std::string& source) {
  const auto vertices = fit.is_object() ? fit.find("vertices") : fit.end();
  if (!fit.is_object() || vertices == fit.end() || !vertices->is_array() || vertices->empty())
    throw Error(fmt::format("{}: no fitted vertices", source));
  Positions points(static_cast<Eigen::Index>(vertices->size()), 2);
  for (std::size_t i = 0; i < vertices->size(); ++i) {
    const nlohmann::json& v = (*vertices)[i];
    if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number())
      throw Error(fmt::format("{}: fitted vertex {} is not a pair of numbers", source, i));
    points(static_cast<Eigen::Index>(i), 0) = v[0].get<double>();
    points(static_cast<Eigen::Index>(i), 1) = v[1].get<double>();
  }
  return points;
}

namespace {

nlohmann::json vertices_json(const Positions& p) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index v = 0; v < p.rows(); ++v) out.push_back({p(v, 0), p(v, 1)});
  return out;
}

}  // namespace

RecountResult recount_image(Database& db, std::int64_t image_id, const Positions& vertices,
                            const ProcessorOptions& options) {
  const ImageRecord old = db.image(image_id);
  const std::string name = fmt::format("image {} ({})", image_id, old.path);
  if (old.status == ImageStatus::failed || !old.section)
    throw Error(fmt::format("{}: failed at ingest, nothing to re-count", name));
  const atlas::Atlas section = db.section_atlas(*old.section);
  if (vertices.rows() != section.mesh.num_vertices() || vertices.cols() != 2)
    throw Error(fmt::format("{}: {} corrected vertices, the atlas of section {} has {}", name, vertices.rows(),
                            *old.section, section.mesh.num_vertices()));
  if (!vertices.allFinite()) throw Error(fmt::format("{}: a corrected vertex is not a finite number", name));

  const std::vector<std::uint8_t> bytes = read_file_bytes(old.path);
  if (sha256_hex(bytes) != old.sha256)
    throw Error(fmt::format("{}: the file has changed since it was ingested (content hash differs)", name));
  image::AnalysisOptions analysis_options = options.analysis;
  analysis_options.pixel_size_um = old.pixel_size_um;  // as the ingest analysed it
  image::check_pixel_size(old.pixel_size_um, name);   // stored by an older, unchecked ingest
  const image::ImageAnalysis analysis = image::analyze_image(image::decode_image(bytes, old.path, options.decode), analysis_options);

  std::vector<std::string> flags;
  for (const auto& issue : analysis.segmentation.quality.issues) {
    if (issue.flag == image::QualityFlag::no_tissue)
      throw Error(fmt::format("{}: the image analysis no longer finds a section: {}", name, issue.reason));
    flags.push_back(issue.reason);
  }

  // The corrected outline's overlap error, as the fitter measures its own fits.
  const fit::Fitter fitter(section, options.fit);
  fit::FitResult corrected;
  corrected.level = options.fit.level;
  corrected.image_size = analysis.segmentation.tissue.size();
  corrected.vertices = vertices;
  // The outline only: its mask is all the error needs.
  const double error =
      fit::overlap_error(fitter.outline_mask(corrected), fit::fit_image(analysis, fit::FitOptions{}).tissue_mask);
  std::vector<std::string> reasons;
  if (error > options.fit.flag_error)
    reasons.push_back(fmt::format("corrected fit: error {:.1f}% is above {:.1f}%", 100 * error,
                                  100 * options.fit.flag_error));
  flags.insert(flags.end(), reasons.begin(), reasons.end());

  const subdiv::Hierarchy fine(section.mesh, kFineLevel);
  QuadCounting counted = count_analysis(analysis, fine, vertices, analysis_options);

  RecountResult result;
  result.previous_error = old.fit_error.value_or(1);
  result.cells_outside = counted.cells_outside;
  nlohmann::json fit = old.fit.is_object() ? old.fit : nlohmann::json::object();
  fit["corrected"] = {{"by", "technician"},
                      {"previous_error", result.previous_error},
                      {"previous_vertices", fit.contains("vertices") ? fit["vertices"] : nlohmann::json::array()}};
  fit["vertices"] = vertices_json(vertices);
  fit["error"] = error;
  fit["flagged"] = !reasons.empty();
  fit["reasons"] = reasons;
  fit["cells_outside"] = counted.cells_outside;
  db.update_image_fit(image_id, fit, error, flags.empty() ? ImageStatus::ok : ImageStatus::flagged, flags,
                      counted.counts);
  result.image = db.image(image_id);
  return result;
}

}  // namespace geneatlas::pipeline
