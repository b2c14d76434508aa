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
#include <string>
#include <vector>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"
#include "geneatlas/pipeline/ingest.h"
#include "geneatlas/subdiv/hierarchy.h"

namespace geneatlas::pipeline {

// Summaries a consumer derives from an image's fine counts (`source` names the image for
// errors), stored with them (store::ImageEntry::summaries).
using Summarizer = std::function<std::vector<store::DerivedSummary>(const store::CountGrid& fine, const std::string& source)>;

struct ProcessorOptions {
  image::DecodeLimits decode;  // checked from each image's header before it is decoded
  image::AnalysisOptions analysis;
  fit::FitOptions fit;
  // Run on every counted image where it is processed (a worker thread or rank), so that
  // the single writer does not (the CLI sets the query engine's: query::ingest_summaries).
  Summarizer summarize;
};

// A detected cell in the fit's pixel frame.
struct LocatedCell {
  Vec2 position;
  store::ExpressionLevel level = store::ExpressionLevel::low;
};

struct QuadCounting {
  store::CountGrid counts;
  int cells_outside = 0;  // cells in no quad (outside the fitted brain)
};

// Counts `cells` into the quads of `fine` (level `fine_level`, quad-tree order; positions
// `fine_positions`, same frame as the cells) and estimates the non-expressing ones from
// the tissue area, density in cells per mm²: a quad's deficit is density x
// tissue_area_um2(its corners) - its expressing cells, a coarser quad's the sum of its
// children's. Each level-0 quad gets max(0, its deficit) none cells, split among its
// children in proportion to their positive deficits, recursively: a quad where more
// expressing cells were found than expected (noise, mostly) takes the excess from its
// neighbours instead of inflating the total (flooring each fine quad at 0 overcounted
// strongly expressing regions by ~10%). So no quad's none exceeds max(0, its deficit) and
// a coarse quad whose descendants all have positive deficits keeps the plain estimate.
// Rounded by ordered dithering in quad-tree order: each quad within one cell of its
// estimate, and an aligned block of equal estimates (a coarser quad) keeps their sum to
// within one cell.
QuadCounting count_cells(const subdiv::Level& fine, int fine_level, const Positions& fine_positions,
                         std::span<const LocatedCell> cells,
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
// several threads. Each image is analysed at its job's pixel size (options.analysis's
// pixel_size_um is not used); a job whose pixel size is outside image::kMinPixelSizeUm ..
// kMaxPixelSizeUm fails.
ImageProcessor make_image_processor(std::vector<atlas::Atlas> sections, ProcessorOptions options = {});

}  // namespace geneatlas::pipeline
