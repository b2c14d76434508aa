#pragma once
// Building an atlas section from a label image (docs/atlas.md): clean the labels, trace the
// boundary network, mesh it coarsely (at most max_quads quads), fit the crease curves to
// the boundaries, smooth the interior, check that no quad inverts up to level 6, measure.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/builder/mesher.h"
#include "geneatlas/builder/fit.h"
#include "geneatlas/builder/ontology.h"
#include "geneatlas/builder/quality.h"

namespace geneatlas::builder {

struct BuildOptions {
  double pixel_um = 25;
  int max_quads = 400;
  int min_piece_px = 12;          // smaller islands join their neighbour
  double min_chain_um = 250;      // shorter boundary pieces between junctions collapse
  double corner_window_um = 100;  // scale of sharp-corner detection
  double corner_angle_deg = 90;   // turns sharper than this become crease vertices
  bool try_variants = true;       // also try other min_chain / corner settings, keep the best
  int check_level = 6;            // no quad may invert up to this level
  MeshOptions mesh;
  FitOptions fit;
};

struct BuildResult {
  atlas::Atlas atlas;
  Quality quality;
  cv::Mat target;  // the region label image the atlas was measured against (value = region id)
};

// `labels`: CV_32S region label image, 0 outside, value v > 0 is regions[i] with id v.
// Throws geneatlas::Error for empty images, fewer than two regions, labels without a
// region table entry.
BuildResult build_atlas(const cv::Mat& labels, const std::vector<atlas::Region>& regions, const BuildOptions& options);

// The grouping of an ontology label image: `acronyms` (default_groups() when empty) ->
// regions with ids 1..G in that order, their colours, names, and the structures they
// cover. Throws geneatlas::Error for an unknown acronym.
struct Grouping {
  std::vector<atlas::Region> regions;
  GroupMap map;
};
Grouping make_grouping(const Ontology& ontology, const std::vector<std::string>& acronyms);

// Ontology-id image -> region label image: roll-up to the groups, then the thin-structure
// default (merge_unassigned).
cv::Mat region_labels(const cv::Mat& ontology_ids, const Grouping& grouping);

// The whole pipeline for a plane of an ontology-labelled image; only regions present in
// the image enter the region table. Attribution and provenance go into the metadata.
BuildResult build_atlas_from_ontology(const cv::Mat& ontology_ids, const Ontology& ontology,
                                      const std::vector<std::string>& acronyms, const BuildOptions& options);

}  // namespace geneatlas::builder
