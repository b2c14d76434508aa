#pragma once
// Re-counting an ingested image after a technician has corrected its fit (paper sec. 3.2,
// end): the image is analysed again at its stored pixel size (the ingest keeps counts, not
// cells), its cells are counted into the level-5 quads of the mesh of the corrected
// level-0 vertices with the ingest's own counting (count_analysis, processor.h), and the
// new fit, counts at every level and status replace the old ones in one transaction
// (Database::update_image_fit), so a failure at any step leaves the stored image as it was.
#include <cstdint>

#include <nlohmann/json.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/pipeline/processor.h"
#include "geneatlas/store/database.h"

namespace geneatlas::pipeline {

// The fitted level-0 vertices of a fit record (fit::to_json: "vertices": [[x, y], ...],
// pixels, y down). Throws geneatlas::Error naming `source` when there are none.
Positions fit_vertices(const nlohmann::json& fit, const std::string& source);

struct RecountResult {
  store::ImageRecord image;  // as stored now
  double previous_error = 1;  // the fit error before the correction
  int cells_outside = 0;      // detected cells outside the corrected mesh
};

// Re-counts image `image_id` of `db` (opened read-write) for `vertices`, its corrected
// fitted level-0 vertices in the image's pixels (one row per vertex of the section's
// atlas). The fit record keeps its other fields and gains "corrected": {"by":
// "technician", "previous_error", "previous_vertices"}; "error" becomes the overlap error
// of the corrected outline. The image is flagged afterwards only for the image analysis's
// quality issues or an error above options.fit.flag_error (8%): the automatic fit's own
// reasons no longer apply. Throws geneatlas::Error, storing nothing, when the image is
// unknown, failed or has no section, its file is missing or no longer the ingested one
// (content hash), or `vertices` has the wrong size or a non-finite value.
RecountResult recount_image(store::Database& db, std::int64_t image_id, const Positions& vertices,
                            const ProcessorOptions& options = {});

}  // namespace geneatlas::pipeline
