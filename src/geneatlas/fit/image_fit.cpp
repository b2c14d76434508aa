#include "geneatlas/fit/image_fit.h"

#include <fmt/format.h>

#include "geneatlas/core/error.h"
#include "geneatlas/fit/from_image.h"
#include "geneatlas/fit/output.h"

namespace geneatlas::fit {

std::vector<Fitter> section_fitters(std::vector<atlas::Atlas> sections, const std::string& section,
                                    const FitOptions& options) {
  std::vector<Fitter> fitters;
  for (atlas::Atlas& a : sections)
    if (section == "auto" || std::to_string(a.section) == section) fitters.emplace_back(std::move(a), options);
  if (fitters.empty()) throw Error(fmt::format("--section {}: no such section in the atlas set", section));
  return fitters;
}

ImageFit fit_analysed_image(const std::vector<Fitter>& fitters, const image::ImageAnalysis& analysis,
                            const std::string& image_file) {
  ImageFit out;
  out.choice = fit_best_section(fitters, fit_image(analysis, fitters.front().options()));
  out.fitter_index = out.choice.best_index;
  out.result = out.choice.best;
  for (const image::QualityIssue& issue : analysis.segmentation.quality.issues) {
    out.result.flagged = true;
    out.result.reasons.push_back("image: " + issue.reason);
  }
  out.record = to_json(out.result);
  out.record["image"]["file"] = image_file;
  out.record["image"]["pixel_size_um"] = analysis.pixel_size_um;
  if (fitters.size() > 1) {
    nlohmann::json candidates = nlohmann::json::array();
    for (std::size_t i = 0; i < fitters.size(); ++i) {
      const atlas::Atlas& a = fitters[i].atlas();
      const std::optional<double>& error = out.choice.errors[i];
      candidates.push_back({{"section", a.section},
                            {"plane", a.plane == atlas::Plane::unknown ? nlohmann::json() : nlohmann::json(atlas::plane_name(a.plane))},
                            {"plane_index", a.plane_index ? nlohmann::json(*a.plane_index) : nlohmann::json()},
                            {"error_affine", out.choice.affine_errors[i]},
                            {"aligned_in_full", static_cast<bool>(out.choice.aligned_in_full[i])},
                            {"error", error ? nlohmann::json(*error) : nlohmann::json()}});
    }
    out.record["section_choice"] = {{"by", "error_affine"},
                                    {"margin", out.choice.margin},
                                    {"screening_ms", out.choice.screening_ms},
                                    {"candidates", candidates}};
  }
  return out;
}

}  // namespace geneatlas::fit
