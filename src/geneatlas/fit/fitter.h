#pragma once
// Fitting an atlas section onto an analysed image: PCA alignment (paper sec. 3.1), then
// iterated least squares on the level-0 vertex positions (sec. 3.2). docs/fitting.md.
//
// Frames: the atlas is in µm with y up; everything the fitter returns is in image pixels
// with y down (image_data.h), related to the atlas by `affine` and the fitted vertices.
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/LU>
#include <Eigen/SparseCore>

#include "geneatlas/atlas/atlas.h"
#include "geneatlas/fit/alignment.h"
#include "geneatlas/fit/energy.h"
#include "geneatlas/fit/image_data.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::fit {

struct FitOptions {
  int level = 3;  // k: the fit works on M^k(x) = S_k x
  // Weight of the deformation term against the fit term. Both are made dimensionless
  // (docs/fitting.md): E = E_f / (W l^2) + deformation_weight * l^2 E_d / N0, with W the
  // sum of the correspondence weights, l = sqrt(tissue area) in pixels and N0 the number
  // of level-0 quads, so the balance depends neither on the image resolution, nor on how
  // densely the boundary is sampled, nor on the atlas's resolution.
  double deformation_weight = 1e-4;
  // A weak pull of every level-0 vertex toward its affinely aligned position, in the same
  // units (per vertex, averaged), that only removes the null space of tangential slides.
  double anchor_weight = 1e-6;
  double normal_cone_degrees = 45;
  double search_radius_fraction = 0.05;  // of the image width
  // Beyond the paper: robust matching. Each iteration drops the matches farther along the
  // normal than max(outlier_floor_fraction * l, outlier_factor * their median distance),
  // so boundary that has no counterpart on the atlas (the cut edge of a missing piece, a
  // tear) does not drag the outline; outlier_factor = 0 keeps every match (the paper).
  double outlier_factor = 4;
  double outlier_floor_fraction = 0.02;  // of l = sqrt(tissue area)
  // Beyond the paper: each PCA candidate is refined by this many iterations of an affine
  // point-to-line fit to the robust matches before the candidates are compared, so that
  // the alignment follows the outline rather than the moments a missing piece has moved.
  int affine_iterations = 10;
  // ... stopping before the linear part moves farther than this (relative Frobenius norm)
  // from the PCA candidate's: a nearly symmetric outline lets a wrong candidate's
  // refinement shear its way onto the tissue.
  double affine_max_change = 0.3;
  // The candidates are compared by trimmed_outline_distance over this fraction of the
  // closest points (alignment.h), robust to that much boundary without a counterpart.
  double candidate_keep = 0.8;
  // Where the atlas's or the tissue's outline is this close to round (alignment.h), the
  // alignment also starts from every 30-degree turn, mirrored or not.
  double round_axis_ratio = 1.2;
  int max_iterations = 30;
  double convergence_px = 0.05;  // stop when no level-k vertex moved more than this
  // Beyond the paper: weight of internal edge points (FitImage::edge_points) against
  // the boundary points; 0 uses the outer boundary only, as the paper does.
  double internal_weight = 0;
  // Beyond the paper: the interior term (docs/fitting.md, "Interior term"). Each vertex of
  // an internal crease curve looks along its normal, within interior_search_um (atlas µm)
  // of where it is, for the step in FitImage::tint that its curve shows between its two
  // regions (the means over interior_window_um on either side); its weight against a
  // boundary point; 0 = outline only, as the paper. Off by default until it is shown never
  // to be worse than the outline fit (docs/fitting.md, "Interior term": measured on 5
  // phantoms so far, better on 4, worse on 1).
  double interior_weight = 0;
  double interior_search_um = 80;
  double interior_window_um = 30;
  // A curve counts as visible when the median step across it is at least this share of
  // the tissue's median tint; fewer than interior_min_matches matched vertices in an image
  // and the fit is the outline fit alone (FitResult::interior says so).
  double interior_min_contrast = 0.08;
  int interior_min_matches = 30;
  bool local_fit = true;
  double flag_error = 0.08;  // flag images whose final error is above this fraction
  // ... or whose affine error is above this one. The paper flags poor affine alignments
  // at 8% (sec. 3.1); here the affine error of well-imaged but warped sections reaches
  // about 9%, and the local fit can squash the atlas onto a broken section, so this
  // catches what the final error no longer shows.
  double flag_affine_error = 0.12;
  // Flag when the affine scale along either principal axis differs from 1 / pixel_size_um
  // by more than this factor, or the two axis scales differ by more than flag_anisotropy.
  double flag_scale_ratio = 1.5;
  double flag_anisotropy = 1.25;
};

// What the interior term found (FitOptions::interior_weight), in the last iteration.
struct InteriorEvidence {
  bool used = false;       // the interior term was part of the fit
  int curves = 0;          // internal crease curves with enough tint on both sides
  int visible_curves = 0;  // ... of them, with a step of at least interior_min_contrast
  int matched = 0;         // crease vertices matched to a tint step
  double median_contrast = 0;  // median |step| over the visible curves / the tissue's median tint
  std::string note;        // why the fit is the outline fit alone, when it is
};

struct FitTimings {
  double affine_ms = 0, local_ms = 0, total_ms = 0;
};

struct FitResult {
  int section = 0;
  std::string atlas_name;
  atlas::Plane plane = atlas::Plane::unknown;  // the section's, from its atlas
  std::optional<int> plane_index;
  int level = 3;
  cv::Size image_size;
  viz::PixelMap affine;  // atlas µm -> pixels, the chosen PCA candidate
  Positions vertices;    // fitted M0 vertex positions, pixels
  double error_affine = 1, error = 1;  // overlap error (fraction of tissue area)
  bool flagged = false;
  std::vector<std::string> reasons;
  int iterations = 0;
  int matched_points = 0;  // correspondences in the last iteration
  double deformation_weight = 0;  // the weight finally used (raised when a step folded)
  InteriorEvidence interior;
  FitTimings timings;
};

// Everything that depends only on the atlas section, computed once; fit() is const and
// may be called for many images (and from several threads). The constructor precomputes
// only what the affine alignment needs; the local fit's operators are built on the first
// fit that needs them (thread-safe, shared by copies), so that ranking many sections by
// their alignment (fit_best_section) costs little.
class Fitter {
 public:
  // Throws geneatlas::Error if the atlas mesh is invalid or has no outer boundary.
  explicit Fitter(atlas::Atlas atlas, FitOptions options = {});

  // Never throws for bad image content (empty or garbage masks, no boundary points): such
  // results come back flagged with reasons. Throws geneatlas::Error only for malformed
  // input (wrong mask type, point and normal counts that differ).
  FitResult fit(const FitImage& image) const;
  // The affine alignment alone (PCA candidates, robust refinement, the choice between
  // them and its flags): fit() without the local fit. `affine_iterations` >= 0 overrides
  // FitOptions::affine_iterations, and `refined_candidates` > 0 refines only that many of
  // the candidates, those whose unrefined outline lies nearest the boundary points (both:
  // a quicker alignment for ranking sections).
  FitResult align(const FitImage& image, int affine_iterations = -1, int refined_candidates = 0) const;

  const atlas::Atlas& atlas() const { return atlas_; }
  const FitOptions& options() const { return options_; }
  const subdiv::Hierarchy& hierarchy() const { return hierarchy_; }
  // Moments of the atlas's level-k outline (µm), what PCA alignment matches.
  const Moments& atlas_moments() const { return atlas_moments_; }
  const std::vector<subdiv::CreaseCurve>& curves() const { return curves_; }
  // Level-k vertex positions (pixels) of a result.
  Positions level_positions(const FitResult& result) const;
  // The fitted outline as a CV_8U mask (255 inside) at the image size.
  cv::Mat outline_mask(const FitResult& result) const;
  // The paper's E_d^k (eq. 2, pixels, with 4^-k) of a result relative to its affine
  // alignment, from the operator precomputed in the atlas frame.
  double deformation_energy(const FitResult& result) const;

 private:
  // The local fit's operators (built by local_operators()).
  struct LocalOperators {
    CurveVertices internal;
    std::vector<int> internal_curve;  // index into curves_ of each internal vertex
    SparseMatrix outer_rows, internal_rows;  // rows of S_k for those vertices, x/y interleaved
    Eigen::SparseMatrix<double> deformation_normal;  // (D S)^T (D S) (x) I_2, atlas frame
    std::vector<std::int8_t> triangle_signs;  // sign of each level-k triangle in the atlas
  };
  struct LazyOperators {
    std::once_flag once;
    std::unique_ptr<const LocalOperators> operators;
  };
  const LocalOperators& local_operators() const;
  // The affine stage of fit(); returns false when the result is final (no tissue, a
  // degenerate mask), with the tissue area in pixels.
  bool align_into(const FitImage& image, int affine_iterations, int refined_candidates, FitResult& result,
                  int& tissue_area) const;
  FitResult finish(FitResult result, std::chrono::steady_clock::time_point start) const;
  viz::PixelMap refine_affine(const FitImage& image, viz::PixelMap map, double tissue_area, int iterations) const;
  void local_fit(const FitImage& image, double tissue_area, FitResult& result) const;
  bool folded(const LocalOperators& local, const Positions& level_positions, double orientation) const;
  // The interior term's targets at the current level-k positions (docs/fitting.md).
  struct InteriorTargets {
    Positions points, normals;
    std::vector<Correspondence> matches;
  };
  InteriorTargets interior_targets(const LocalOperators& local, const TintImage& tint, const Positions& level,
                                   double um_to_px, InteriorEvidence& evidence) const;

  atlas::Atlas atlas_;
  FitOptions options_;
  subdiv::Hierarchy hierarchy_;
  std::vector<subdiv::CreaseCurve> curves_;
  SparseMatrix subdivision_;  // S_k
  Positions atlas_level_;     // S_k * atlas M0 positions (µm)
  Moments atlas_moments_;
  std::vector<std::vector<int>> outline_;  // outer loops; holes left out
  CurveVertices outer_;
  std::shared_ptr<LazyOperators> local_ = std::make_shared<LazyOperators>();
};

// One-shot wrapper: precompute and fit.
FitResult fit_atlas(const atlas::Atlas& atlas, const FitImage& image, const FitOptions& options = {});

// `--section auto`: the section whose outline agrees best with the tissue up to an affine
// map (least error_affine): the local fit can bend any section's outline onto the tissue,
// so the final errors hardly tell sections apart. Every section is first aligned on a
// copy of the image scaled down to at most `screen_width_px` wide, with
// `screen_affine_iterations` refinement steps, which ranks them by outline shape; the
// `aligned_sections` best-ranked are then aligned at full resolution, and the one with
// the least affine error among them is fitted in full. In both steps a section whose
// alignment scales the atlas far from the image's pixel size, or stretches it (the
// FitOptions flag rules), ranks after every section whose alignment does not.
struct SectionChoiceOptions {
  int aligned_sections = 3;
  int screen_width_px = 500;
  int screen_affine_iterations = 3;
  // In the screening, the candidate poses refined per section (Fitter::align): a nearly
  // round outline has 28, most of them far off before any refinement.
  int screen_refined_candidates = 6;
  // A section is not screened at all when the PCA alignment alone (the principal axes,
  // before refinement, which moves them little) breaks the scale rules by this factor
  // more (scale beyond 1.5 x 1.25, stretch beyond 1.25 x 1.25): it would rank after every
  // plausible section anyway.
  double screen_scale_slack = 1.25;
};
struct SectionChoice {
  FitResult best;
  std::size_t best_index = 0;  // into the fitter list
  // Per fitter, same order: the affine error (at full resolution for the sections aligned
  // so, of the screening for the others), and the error after the local fit (the chosen
  // section only).
  std::vector<double> affine_errors;
  std::vector<bool> aligned_in_full;
  std::vector<std::optional<double>> errors;
  double margin = 1;  // second-least full-resolution affine error minus the least (1 with one section)
  double screening_ms = 0;  // wall time of the screening of every section
};
// Throws geneatlas::Error if `fitters` is empty.
SectionChoice fit_best_section(const std::vector<Fitter>& fitters, const FitImage& image,
                               const SectionChoiceOptions& options = {});

// `image` scaled by `factor` (< 1): the mask by area averaging (tissue where at least half
// a pixel is), the boundary points moved and thinned to about one per output pixel of
// outline, internal edges dropped, the pixel size divided by the factor.
FitImage scaled_fit_image(const FitImage& image, double factor);

}  // namespace geneatlas::fit
