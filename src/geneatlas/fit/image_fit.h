#pragma once
// What `geneatlas fit` does with an analysed section image, for the CLI and the Python
// module alike: fit one section, or every section and keep the best (fit_best_section),
// add the image analysis's quality issues to the reasons ("image: ...", flagging the fit),
// and the fit record (docs/fitting.md).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geneatlas/fit/fitter.h"
#include "geneatlas/image/analysis.h"

namespace geneatlas::fit {

// A fitter per section of `sections` whose number is `section`, or per section when it is
// "auto". Throws geneatlas::Error naming `section` when none matches.
std::vector<Fitter> section_fitters(std::vector<atlas::Atlas> sections, const std::string& section,
                                    const FitOptions& options = {});

struct ImageFit {
  FitResult result;
  std::size_t fitter_index = 0;  // of the fitted section, into the fitters
  SectionChoice choice;          // every section's errors
  // to_json(result) with image.file and image.pixel_size_um, and with several fitters
  // section_choice: {by: "error_affine", margin, screening_ms, candidates: [{section, plane,
  // plane_index, error_affine, aligned_in_full, error (the chosen section's, else null)}]}.
  nlohmann::json record;
};

// `image_file` names the image in the record. Throws geneatlas::Error if `fitters` is empty.
ImageFit fit_analysed_image(const std::vector<Fitter>& fitters, const image::ImageAnalysis& analysis,
                            const std::string& image_file);

}  // namespace geneatlas::fit
