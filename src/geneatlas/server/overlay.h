#pragma once
// The picture of an image with its fitted atlas drawn over it (paper fig. 11), for
// GET /api/images/{id}/overlay.png, and the checks on a technician's corrected fit.
#include <string>

#include <opencv2/core.hpp>

#include "geneatlas/core/geometry.h"
#include "geneatlas/server/section_views.h"

namespace geneatlas::server {

// PNG bytes: `pixels` (8-bit gray or BGR) with the level-min(3, max_mesh_level) quads in
// thin grey and the limit crease curves (at max_mesh_level, at most 4) in colour: the
// outer boundary green, internal curves yellow. `control_points` are the fitted level-0
// vertices in the image's pixels. Images wider than `max_width` are scaled down to it
// (subdivision commutes with scaling, so the mesh is scaled by its control points).
std::string overlay_png(const SectionView& section, const cv::Mat& pixels, const Positions& control_points,
                        int max_width = 1600);

// Parses {"control_points": [x0, y0, x1, y1, ...]} for `section` on an image of
// `width` x `height` pixels. Throws HttpError 400 when the count is not twice the atlas's
// level-0 vertices, a value is not a finite number, a point lies outside the image, or a
// level-0 quad is turned over relative to `fitted` (the mesh would fold).
Positions parse_corrected_fit(const nlohmann::json& body, const SectionView& section, int width, int height,
                              const Positions& fitted);

}  // namespace geneatlas::server
