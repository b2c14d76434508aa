#pragma once
// The fitter's input from the image module's analysis of a section image.
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/image_data.h"
#include "geneatlas/image/analysis.h"

namespace geneatlas::fit {

// Tissue = the section's outline with holes filled (the atlas fits the outline); boundary
// points and internal edges with their normals; the background tint with the detected
// cells and dense stained areas taken out (tint.h), only where `options` use the interior
// term (interior_weight > 0: the tint costs about half a second on a whole section). The
// image module puts pixel centres at integers, the fitter (like viz) at i + 0.5, so points
// are shifted by half a pixel.
FitImage fit_image(const image::ImageAnalysis& analysis, const FitOptions& options);

}  // namespace geneatlas::fit
