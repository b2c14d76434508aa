#pragma once
// What a fit hands on: its JSON record, a label image of the fitted regions, and an
// overlay of the fitted crease network on the image (the paper's figure 11).
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "geneatlas/fit/fitter.h"

namespace geneatlas::fit {

// {"section", "atlas", "plane" ("sagittal", "coronal" or null), "plane_index" (the
// section's index along its normal axis in the label volume, or null), "level", "image": {"width", "height"}, "affine": {"linear": [[a, b],
// [c, d]], "offset": [x, y]} (pixel = linear * atlas_um + offset), "vertices": [[x, y] ...]
// (fitted M0, pixels, y down), "error_affine", "error" (fractions), "flagged", "reasons",
// "iterations", "matched_points", "deformation_weight", "interior": {"term" ("anatomy" or
// "outline only"), "curves", "visible_curves", "matched", "median_contrast", "note"},
// "timings_ms": {"affine", "local", "total"}}. docs/fitting.md.
nlohmann::json to_json(const FitResult& result);

// CV_16U at the image size: 1 + the index of the pixel's region in the atlas's region
// table, 0 outside the fitted brain; drawn from the level-k quads.
cv::Mat label_image(const Fitter& fitter, const FitResult& result);

// BGR copy of `image` (gray or BGR, 8-bit, the fitted image's size) with the fitted
// crease curves drawn on it: the outer boundary in green, internal curves in yellow.
cv::Mat draw_overlay(const Fitter& fitter, const FitResult& result, const cv::Mat& image);

}  // namespace geneatlas::fit
