#pragma once
// Region label images: CV_32S, one pixel per voxel, y down. Value 0 is outside the brain,
// 1..R is atlas region index + 1; during the roll-up, -1 marks brain pixels that lie in no
// atlas group (fiber tracts, ventricles, unassigned grey).
#include <opencv2/core.hpp>

#include "geneatlas/builder/ontology.h"

namespace geneatlas::builder {

// Ontology ids -> group index + 1 (0 stays outside, ids in no group -> -1). Throws
// geneatlas::Error for an id the ontology does not know.
cv::Mat roll_up(const cv::Mat& ontology_ids, const GroupMap& groups);

// The thin-structure default (docs/atlas.md): every -1 pixel takes the region of the
// nearest grey-matter pixel (Euclidean nearest-label propagation), so fiber tracts and
// ventricles are split between the grey regions beside them. Throws geneatlas::Error when
// the image has no grey-matter pixel.
cv::Mat merge_unassigned(const cv::Mat& rolled);

// Makes a label image meshable: connected pieces (4-connected) of a region or of the
// outside smaller than `min_piece_px` join the label they border most; a 2x2 window
// whose diagonal pixels share a label that its other two lack (a pinch point) is opened by
// relabelling one of the others. Larger disconnected pieces of a region are kept.
cv::Mat clean_labels(const cv::Mat& labels, int min_piece_px);

// Pixel count of each label 0..max_label.
std::vector<int> label_areas(const cv::Mat& labels, int max_label);

}  // namespace geneatlas::builder
