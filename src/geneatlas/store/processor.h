#pragma once
// The real per-image processing of an ingest (paper sec. 4.1): decode, image analysis
// (tissue, boundary, cells with levels), fit of the section's atlas (the manifest's
// section, or the best-fitting one), then counting: each detected cell goes to the fitted
// level-5 quad that contains it (exact point location on the deformed mesh,
// subdiv::QuadLocator), and each quad's "none" count is the image analysis's estimate of
// non-expressing cells for the tissue area that quad covers.
//
// Frames: the fit works in pixels with y down and pixel (i, j) centred at (i + 0.5, j + 0.5)
// (fit/image_data.h); image analysis puts that centre at (i, j) (image/boundary.h). Counting
// uses the fit's frame and converts.
#include <array>
#include <functional>
#include <span>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/store/ingest.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::store {

struct ProcessorOptions {
  image::AnalysisOptions analysis;
  fit::FitOptions fit;
};

// A detected cell in the fit's pixel frame.
struct LocatedCell {
  Vec2 position;
  ExpressionLevel level = ExpressionLevel::low;
};

struct QuadCounting {
  CountGrid counts;
  int cells_outside = 0;  // cells in no quad (outside the fitted brain)
};

// Counts `cells` into the quads of `fine` (positions `fine_positions`, same frame as the
// cells). none of quad q = round(max(0, density * tissue_area_um2(corners of q) - its
// expressing cells)), density in cells per mm².
QuadCounting count_cells(const subdiv::Level& fine, const Positions& fine_positions, std::span<const LocatedCell> cells,
                         const std::function<double(const std::array<Vec2, 4>&)>& tissue_area_um2,
                         double density_per_mm2);

// The counting stage of an ingest: the analysis's cells, and its tissue for the "none"
// estimate, counted into the level-kFineLevel quads of the mesh whose level-0 vertices are
// `vertices` (the fit's pixel frame). `fine` is the section's hierarchy up to that level.
// Used by the processor and by a re-count after a corrected fit (recount.h).
QuadCounting count_analysis(const image::ImageAnalysis& analysis, const subdiv::Hierarchy& fine,
                            const Positions& vertices, const image::AnalysisOptions& options);

// The processor for `sections` (level-0 atlases; at least one). Per-section precomputation
// (fitters, level-5 topology) happens here, once; the processor is then called from
// several threads.
ImageProcessor make_image_processor(std::vector<atlas::Atlas> sections, ProcessorOptions options = {});

}  // namespace geneatlas::store
