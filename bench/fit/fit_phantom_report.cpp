// Accuracy report over phantom images (docs/phantoms.md) of the default atlas sections,
// each analysed and fitted exactly as `geneatlas fit --section N` does (cmd_fit.cpp):
// overlap error after the full fit and after the affine alignment, per-region Dice of the
// fitted label image against the phantom's true label image, fit time (after image
// analysis, one core), flagged images with their reasons, and how many bad-mode phantoms
// (`phantom --bad`) are flagged.
// Usage: fit_phantom_report [count=100] [bad_count=20] [pixel_size_um=3.3] [first_seed=1]
//        [deformation_weight=default] [internal_weight=0] [level=3] [plane=sagittal] [choose=0]
//        [interior_weight=default] [anatomy_contrast=-1] [structures=1]
// (deformation_weight, internal_weight and level tune FitOptions; internal_weight > 0 also
// makes the image module find internal edges, as `geneatlas fit --internal-weight` does;
// plane: the default sections the phantoms are made of, sagittal or coronal; choose = 1
// also runs `--section auto` over the whole default set, both planes, and counts how often
// it chooses the phantom's own section, the one nearest to its plane)
// (a larger pixel size gives smaller images; the canvas keeps its physical size).
// Every image is also fitted without the interior term (outline only), and both fits'
// Dice and median M0 vertex offsets from the truth (all, and interior vertices) are
// printed; anatomy_contrast < 0 draws it per slide; structures = 0 leaves the CCF out of
// the phantoms' tint (when the CCF is in $GENEATLAS_SHARED_DATA_DIR/allen_ccf2017).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <optional>
#include <filesystem>
#include <memory>
#include <optional>
#include <regex>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/from_image.h"
#include "geneatlas/fit/output.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/boundary.h"
#include "geneatlas/phantom/phantom.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/viz/raster.h"

#include "statistics.h"

namespace {

using namespace geneatlas;

using geneatlas::bench::mean;
using geneatlas::bench::percentile;

// Mean over the regions present in either label image of the region's Dice; one pass
// over the pixels instead of one per region (sections have hundreds of regions).
double mean_region_dice(const cv::Mat& fitted, const cv::Mat& truth, std::size_t num_regions) {
  std::vector<long> fitted_count(num_regions + 1, 0), truth_count(num_regions + 1, 0), both(num_regions + 1, 0);
  for (int y = 0; y < truth.rows; ++y) {
    const auto* f = fitted.ptr<std::uint16_t>(y);
    const auto* t = truth.ptr<std::uint16_t>(y);
    for (int x = 0; x < truth.cols; ++x) {
      ++fitted_count[f[x]];
      ++truth_count[t[x]];
      if (f[x] == t[x]) ++both[t[x]];
    }
  }
  double sum = 0;
  int present = 0;
  for (std::size_t r = 1; r <= num_regions; ++r) {
    if (fitted_count[r] + truth_count[r] == 0) continue;
    sum += 2.0 * both[r] / (fitted_count[r] + truth_count[r]);
    ++present;
  }
  return present ? sum / present : 1;
}

// A reason without its measured numbers, so that reasons of one kind are counted together.
std::string reason_kind(const std::string& reason) {
  static const std::regex number("[0-9]+(\\.[0-9]+)?");
  return std::regex_replace(reason, number, "#");
}

struct Section {
  phantom::PhantomGenerator generator;
  fit::Fitter fitter;
  fit::Fitter baseline;  // the same options without the interior term (outline only)
  std::vector<char> interior;  // per M0 vertex: not on the outer boundary
};

// Median distance (µm) of the fitted M0 vertices from the true ones, over the vertices
// with `select` set (all when empty).
double median_offset_um(const fit::FitResult& result, const phantom::PhantomTruth& truth, const std::vector<char>& select) {
  const Positions true_px = viz::to_pixels(truth.m0_deformed_um, truth.pixel_map);
  std::vector<double> offsets;
  for (Eigen::Index v = 0; v < true_px.rows(); ++v)
    if (select.empty() || select[v]) offsets.push_back((result.vertices.row(v) - true_px.row(v)).norm() * truth.pixel_size_um);
  return percentile(offsets, 0.5);
}

// What the phantom's truth says about one fit, for the failure classification.
struct Diagnosis {
  std::string artefacts;
  double segmentation_error = 0;  // image module's mask vs the true outline (overlap error)
  bool candidate_ok = true;       // the chosen PCA candidate has the true orientation and handedness
  double true_error = 0;          // fitted outline vs the true outline
  double lost = 0;                // brain without tissue (missing piece, tear) / tissue area
  // The same fit on the true outline (boundary points from image::outer_boundary).
  fit::FitResult on_truth;
  double on_truth_dice = 0;
  bool on_truth_candidate_ok = true;
};

struct Outcome {
  fit::FitResult result;  // the fit of the phantom's own section
  double dice = 0;
  Diagnosis diagnosis;
  fit::FitResult baseline;  // outline only
  double baseline_dice = 0;
  double offset_um = 0, interior_offset_um = 0, baseline_offset_um = 0, baseline_interior_offset_um = 0;
  double tint_ms = 0;  // fit::fit_image (the background tint), one core
  double anatomy_contrast = 0;
  std::optional<int> chosen_section;  // by --section auto over the default set (choose = 1)
  double choice_seconds = 0;
};

// The section's outline with holes (ventricles) filled, as the image module's mask is.
cv::Mat filled_outline(const cv::Mat& mask) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::Mat out(mask.size(), CV_8U, cv::Scalar(0));
  cv::drawContours(out, contours, -1, cv::Scalar(255), cv::FILLED);
  return out;
}

// A segmentation that is exactly the true outline, for fitting without segmentation errors.
image::Segmentation true_segmentation(const cv::Mat& outline) {
  image::Segmentation s;
  s.mask = outline;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(outline.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::sort(contours.begin(), contours.end(),
            [](const auto& a, const auto& b) { return cv::contourArea(a) > cv::contourArea(b); });
  s.outlines = contours;
  return s;
}

// The true atlas -> pixel linear map is the phantom's pixel map after its affine part
// (the warp is small); the chosen candidate agrees in orientation and handedness when
// their quotient has a positive determinant and trace. A coronal section is its own
// mirror image across the midline, so there only dorsal has to stay dorsal.
bool same_orientation(const Eigen::Matrix2d& chosen, const phantom::PhantomTruth& truth, atlas::Plane plane) {
  const Eigen::Matrix2d quotient = (truth.pixel_map.linear * truth.affine.linear).inverse() * chosen;
  if (plane == atlas::Plane::coronal) return quotient(1, 1) > 0;
  return quotient.determinant() > 0 && quotient.trace() > 0;
}

// Flagged or failed images are printed with the fit on the true outline (a second fit).
bool needs_diagnosis(const Outcome& o) { return o.result.flagged || !o.diagnosis.candidate_ok || o.dice < 0.9; }

class Runner {
 public:
  Runner(double pixel_size_um, fit::FitOptions fit_options, atlas::Plane plane, bool choose,
         std::optional<double> anatomy_contrast, bool structures)
      : pixel_size_um_(pixel_size_um), fit_options_(fit_options), anatomy_contrast_(anatomy_contrast) {
    for (const atlas::Atlas& a : atlas::default_atlas_set()) {
      if (a.plane == plane) section_numbers_.push_back(a.section);
      if (choose) all_fitters_.emplace_back(a, fit_options_);
    }
    const std::filesystem::path ccf = std::filesystem::path(GENEATLAS_SHARED_DATA_DIR) / "allen_ccf2017";
    if (!structures) return;
    if (std::filesystem::exists(ccf / "annotation_25.nrrd")) structures_ = std::make_unique<phantom::StructureSource>(ccf);
    else std::fprintf(stderr, "no CCF at %s: the phantoms' tint shows the regions only\n", ccf.string().c_str());
  }

  const std::vector<int>& section_numbers() const { return section_numbers_; }

  Outcome run(int section, std::uint64_t seed, bool bad) {
    Section& s = section_for(section);
    phantom::PhantomOptions options;
    options.seed = seed;
    options.gene_seed = seed;
    options.pixel_size_um = pixel_size_um_;
    options.min_width_px = static_cast<int>(3500 * phantom::PhantomOptions{}.pixel_size_um / pixel_size_um_);
    options.min_height_px = static_cast<int>(2000 * phantom::PhantomOptions{}.pixel_size_um / pixel_size_um_);
    options.artefacts = phantom::Artefacts::random(seed);
    options.artefacts.bad = bad;
    options.anatomy_contrast = anatomy_contrast_;
    const phantom::Phantom p = s.generator.generate(options);

    // As cmd_fit.cpp: analysis, fit image, fit, then the image's quality issues flag it.
    image::AnalysisOptions analysis_options;
    analysis_options.pixel_size_um = pixel_size_um_;
    analysis_options.find_internal_edges = fit_options_.internal_weight > 0;
    const image::ImageAnalysis analysis = image::analyze_image(p.image, analysis_options);
    const auto tint_start = std::chrono::steady_clock::now();
    const fit::FitImage input = fit::fit_image(analysis, fit_options_);
    Outcome outcome;
    outcome.tint_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tint_start).count();
    outcome.anatomy_contrast = p.truth.anatomy_contrast;
    if (!all_fitters_.empty()) {
      const auto start = std::chrono::steady_clock::now();
      fit::SectionChoice choice = fit::fit_best_section(all_fitters_, input);
      outcome.choice_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      outcome.chosen_section = choice.best.section;
      if (choice.best.section == section) outcome.result = std::move(choice.best);
    }
    if (outcome.chosen_section != section) outcome.result = s.fitter.fit(input);
    outcome.baseline = s.baseline.fit(input);
    for (const image::QualityIssue& issue : analysis.segmentation.quality.issues) {
      outcome.result.flagged = true;
      outcome.result.reasons.push_back("image: " + issue.reason);
    }
    const std::size_t regions = s.generator.atlas().regions.size();
    outcome.dice = mean_region_dice(fit::label_image(s.fitter, outcome.result), p.labels, regions);
    outcome.baseline_dice = mean_region_dice(fit::label_image(s.baseline, outcome.baseline), p.labels, regions);
    outcome.offset_um = median_offset_um(outcome.result, p.truth, {});
    outcome.interior_offset_um = median_offset_um(outcome.result, p.truth, s.interior);
    outcome.baseline_offset_um = median_offset_um(outcome.baseline, p.truth, {});
    outcome.baseline_interior_offset_um = median_offset_um(outcome.baseline, p.truth, s.interior);

    Diagnosis& d = outcome.diagnosis;
    d.artefacts = p.truth.artefacts.to_string();
    const cv::Mat outline = filled_outline(p.mask);
    d.segmentation_error = fit::overlap_error(analysis.segmentation.mask, outline);
    d.lost = fit::overlap_error(filled_outline(p.labels > 0), outline);
    d.candidate_ok = same_orientation(outcome.result.affine.linear, p.truth, s.generator.atlas().plane);
    d.true_error = fit::overlap_error(s.fitter.outline_mask(outcome.result), outline);
    if (!needs_diagnosis(outcome)) return outcome;
    image::BoundaryOptions boundary_options;
    boundary_options.refine_subpixel = false;
    const image::Segmentation truth_segmentation = true_segmentation(outline);
    const image::BoundaryPoints boundary = image::outer_boundary(truth_segmentation, pixel_size_um_, boundary_options);
    fit::FitImage truth_input;
    truth_input.tissue_mask = outline;
    truth_input.boundary_points = boundary.points.rowwise() + Eigen::RowVector2d(0.5, 0.5);
    truth_input.boundary_normals = boundary.normals;
    truth_input.pixel_size_um = pixel_size_um_;
    d.on_truth = s.fitter.fit(truth_input);
    d.on_truth_dice = mean_region_dice(fit::label_image(s.fitter, d.on_truth), p.labels, regions);
    d.on_truth_candidate_ok = same_orientation(d.on_truth.affine.linear, p.truth, s.generator.atlas().plane);
    return outcome;
  }

 private:
  Section& section_for(int number) {
    auto it = sections_.find(number);
    if (it == sections_.end()) {
      const atlas::Atlas& a = atlas::default_section(number);
      fit::FitOptions baseline = fit_options_;
      baseline.interior_weight = 0;
      auto section = std::make_unique<Section>(Section{
          phantom::PhantomGenerator(a, 5, structures_ ? structures_->slice_for(a) : std::nullopt),
          fit::Fitter(a, fit_options_), fit::Fitter(a, baseline), std::vector<char>(a.mesh.num_vertices(), 1)});
      const fit::Fitter& f = section->fitter;
      for (const subdiv::CreaseCurve& curve : f.curves())
        if (curve.on_outer_boundary())
          for (int v : subdiv::curve_vertex_ids(f.hierarchy(), curve, 0)) section->interior[v] = 0;
      it = sections_.emplace(number, std::move(section)).first;
    }
    return *it->second;
  }

  double pixel_size_um_;
  fit::FitOptions fit_options_;
  std::optional<double> anatomy_contrast_;
  std::unique_ptr<phantom::StructureSource> structures_;
  std::vector<int> section_numbers_;
  std::vector<fit::Fitter> all_fitters_;  // the whole default set, for the section choice
  std::map<int, std::unique_ptr<Section>> sections_;
};

// The first cause, by the phantom's truth, of a fit that was flagged or went wrong.
std::string failure_cause(const Outcome& o) {
  const Diagnosis& d = o.diagnosis;
  constexpr double kSegmentationTolerance = 0.02, kFitTolerance = 0.03, kDiceTolerance = 0.9;
  constexpr double kLostTolerance = 0.05;
  if (d.segmentation_error > kSegmentationTolerance) return "segmentation (mask differs from the true outline)";
  if (d.lost > kLostTolerance) return "tissue missing (over 5% of the brain's area cut off or torn)";
  if (!d.candidate_ok) return "wrong PCA candidate (sign or mirror)";
  if (d.true_error > kFitTolerance || o.dice < kDiceTolerance) return "local fit (right candidate, wrong result)";
  return "flag threshold (the fit is right)";
}

void print_diagnosis(int seed, int section, const Outcome& o) {
  const Diagnosis& d = o.diagnosis;
  std::printf("  seed %3d s%-2d %-34s lost %4.1f%% seg %5.1f%% cand %s err %5.1f%% true %5.1f%% dice %.3f | on true outline: "
              "cand %s err %5.1f%% dice %.3f%s | %s\n",
              seed, section, d.artefacts.c_str(), 100 * d.lost, 100 * d.segmentation_error, d.candidate_ok ? "ok " : "BAD",
              100 * o.result.error, 100 * d.true_error, o.dice,
              d.on_truth_candidate_ok ? "ok " : "BAD", 100 * d.on_truth.error, d.on_truth_dice,
              d.on_truth.flagged ? " flagged" : "", failure_cause(o).c_str());
  for (const std::string& r : o.result.reasons) std::printf("      - %s\n", r.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  const int count = argc > 1 ? std::stoi(argv[1]) : 100;
  const int bad_count = argc > 2 ? std::stoi(argv[2]) : 20;
  const double pixel_size_um = argc > 3 ? std::stod(argv[3]) : geneatlas::image::kDefaultPixelSizeUm;
  // Normal phantom i (0-based) has seed first_seed + i and section (seed - 1) mod 11 + 1;
  // other seeds give a separate set for tuning.
  const int first_seed = argc > 4 ? std::stoi(argv[4]) : 1;
  const atlas::Plane plane = argc > 8 ? atlas::parse_plane(argv[8]) : atlas::Plane::sagittal;
  const bool choose = argc > 9 && std::stoi(argv[9]) != 0;
  fit::FitOptions fit_options;
  if (argc > 5) fit_options.deformation_weight = std::stod(argv[5]);
  if (argc > 6) fit_options.internal_weight = std::stod(argv[6]);
  if (argc > 7) fit_options.level = std::stoi(argv[7]);
  if (argc > 10) fit_options.interior_weight = std::stod(argv[10]);
  std::optional<double> anatomy_contrast;  // negative: drawn per slide
  if (argc > 11 && std::stod(argv[11]) >= 0) anatomy_contrast = std::stod(argv[11]);
  cv::setNumThreads(1);  // one core, as the speed goal says
  const bool structures = argc <= 12 || std::stoi(argv[12]) != 0;  // 0: the tint shows the regions only
  Runner runner(pixel_size_um, fit_options, plane, choose, anatomy_contrast, structures);
  std::vector<double> baseline_dice, offsets, interior_offsets, baseline_offsets, baseline_interior_offsets, tint_ms,
      baseline_ms;
  int interior_used = 0;
  const std::vector<int>& sections = runner.section_numbers();

  std::vector<double> errors, errors_affine, dice, fit_ms, unflagged_errors, unflagged_dice;
  std::map<std::string, int> reasons, causes, silent_causes;
  std::printf("flagged or failed images (seg: image module's mask vs the true outline; cand: orientation of the "
              "chosen PCA candidate; err: vs the image's mask; true: vs the true outline):\n");
  std::map<int, std::vector<double>> section_errors;
  std::map<int, int> section_flagged;
  int flagged = 0, right_sections = 0;
  std::vector<std::string> wrong_sections;
  std::vector<double> choice_seconds;
  cv::Size size;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < count; ++i) {
    const int seed = first_seed + i;
    const int section = sections[(seed - 1) % sections.size()];  // the same pair whatever first_seed
    const Outcome o = runner.run(section, static_cast<std::uint64_t>(seed), false);
    size = o.result.image_size;
    errors.push_back(o.result.error);
    errors_affine.push_back(o.result.error_affine);
    dice.push_back(o.dice);
    fit_ms.push_back(o.result.timings.total_ms);
    baseline_dice.push_back(o.baseline_dice);
    offsets.push_back(o.offset_um);
    interior_offsets.push_back(o.interior_offset_um);
    baseline_offsets.push_back(o.baseline_offset_um);
    baseline_interior_offsets.push_back(o.baseline_interior_offset_um);
    tint_ms.push_back(o.tint_ms);
    baseline_ms.push_back(o.baseline.timings.total_ms);
    interior_used += o.result.interior.used;
    std::printf("  seed %3d s%-2d anatomy %.2f interior %-12s curves %2d/%2d matched %4d contrast %.2f | Dice %.4f -> %.4f"
                " | interior offset %5.1f -> %5.1f um, all %5.1f -> %5.1f um | fit %4.0f -> %4.0f ms (tint %3.0f ms)\n",
                seed, section, o.anatomy_contrast, o.result.interior.used ? "anatomy" : "outline only",
                o.result.interior.visible_curves, o.result.interior.curves, o.result.interior.matched,
                o.result.interior.median_contrast, o.baseline_dice, o.dice, o.baseline_interior_offset_um,
                o.interior_offset_um, o.baseline_offset_um, o.offset_um, o.baseline.timings.total_ms,
                o.result.timings.total_ms, o.tint_ms);
    flagged += o.result.flagged;
    if (!o.result.flagged) {
      unflagged_errors.push_back(o.result.error);
      unflagged_dice.push_back(o.dice);
    }
    section_errors[section].push_back(o.result.error);
    section_flagged[section] += o.result.flagged;
    for (const std::string& r : o.result.reasons) ++reasons[reason_kind(r)];
    if (o.chosen_section) {
      choice_seconds.push_back(o.choice_seconds);
      if (*o.chosen_section == section) ++right_sections;
      else wrong_sections.push_back(fmt::format("{} -> {}", section, *o.chosen_section));
    }
    if (needs_diagnosis(o)) {
      if (o.result.flagged) ++causes[failure_cause(o)];
      else ++silent_causes[failure_cause(o)];
      print_diagnosis(seed, section, o);
    }
  }
  int bad_flagged = 0;
  for (int i = 0; i < bad_count; ++i) {
    const int section = sections[i % sections.size()];
    bad_flagged += runner.run(section, static_cast<std::uint64_t>(100001 + i), true).result.flagged;
  }
  const double minutes = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / 60;

  std::printf("%d phantoms of the default %s sections (%d..%d in turn), seeds %d..%d, random artefacts, %.2f um/px (last image %d x %d px), fit of the known section\n",
              count, std::string(atlas::plane_name(plane)).c_str(), sections.front(), sections.back(), first_seed, first_seed + count - 1, pixel_size_um, size.width, size.height);
  std::printf("error after the full fit: median %.2f%%  p95 %.2f%%  max %.2f%%   (goals <= 1.5%%, <= 3%%)\n",
              100 * percentile(errors, 0.5), 100 * percentile(errors, 0.95), 100 * percentile(errors, 1.0));
  std::printf("error affine only:        median %.2f%%  p95 %.2f%%  max %.2f%%\n", 100 * percentile(errors_affine, 0.5),
              100 * percentile(errors_affine, 0.95), 100 * percentile(errors_affine, 1.0));
  std::printf("mean region Dice (fitted vs true labels): mean %.4f  median %.4f  min %.4f   (goal mean >= 0.92)\n",
              mean(dice), percentile(dice, 0.5), percentile(dice, 0.0));
  std::printf("fit time after image analysis, one core: median %.0f ms  p95 %.0f ms\n", percentile(fit_ms, 0.5),
              percentile(fit_ms, 0.95));
  if (!unflagged_errors.empty())
    std::printf("unflagged images only (%zu): error median %.2f%%  p95 %.2f%%  max %.2f%%; mean region Dice %.4f\n",
                unflagged_errors.size(), 100 * percentile(unflagged_errors, 0.5),
                100 * percentile(unflagged_errors, 0.95), 100 * percentile(unflagged_errors, 1.0),
                mean(unflagged_dice));
  std::printf("per section: median error after the full fit, flagged\n");
  for (const auto& [section, e] : section_errors)
    std::printf("  section %2d: %6.2f%%  %d of %zu flagged\n", section, 100 * percentile(e, 0.5),
                section_flagged[section], e.size());
  std::printf("flagged: %d of %d\n", flagged, count);
  for (const auto& [reason, n] : reasons) std::printf("  %3d x %s\n", n, reason.c_str());
  std::printf("flagged images by cause (phantom truth):\n");
  for (const auto& [cause, n] : causes) std::printf("  %3d x %s\n", n, cause.c_str());
  if (!silent_causes.empty()) std::printf("unflagged images with a wrong candidate or Dice < 0.9, by cause:\n");
  for (const auto& [cause, n] : silent_causes) std::printf("  %3d x %s\n", n, cause.c_str());
  std::printf("bad-mode phantoms flagged: %d of %d\n", bad_flagged, bad_count);
  if (!choice_seconds.empty())
    std::printf("--section auto over the default set: the phantom's own section for %d of %d (%.0f%%, goal >= 95%%), "
                "median %.2f s, max %.2f s; wrong: %s\n",
                right_sections, count, 100.0 * right_sections / count, percentile(choice_seconds, 0.5),
                percentile(choice_seconds, 1.0), fmt::format("{}", fmt::join(wrong_sections, ", ")).c_str());
  std::printf("fit options: deformation_weight %g, internal_weight %g, level %d, interior_weight %g\n",
              fit_options.deformation_weight, fit_options.internal_weight, fit_options.level, fit_options.interior_weight);
  std::printf("before (outline only) -> after (interior term), same images:\n");
  std::printf("  mean region Dice %.4f -> %.4f (median %.4f -> %.4f)\n", mean(baseline_dice), mean(dice),
              percentile(baseline_dice, 0.5), percentile(dice, 0.5));
  std::printf("  interior M0 vertex offset, median of the per-image medians %.1f -> %.1f um (per image %.1f-%.1f -> %.1f-%.1f)\n",
              percentile(baseline_interior_offsets, 0.5), percentile(interior_offsets, 0.5),
              percentile(baseline_interior_offsets, 0), percentile(baseline_interior_offsets, 1),
              percentile(interior_offsets, 0), percentile(interior_offsets, 1));
  std::printf("  all M0 vertices: %.1f -> %.1f um\n", percentile(baseline_offsets, 0.5), percentile(offsets, 0.5));
  std::printf("  fit time median %.0f -> %.0f ms, + tint %.0f ms median; interior term used on %d of %d images\n",
              percentile(baseline_ms, 0.5), percentile(fit_ms, 0.5), percentile(tint_ms, 0.5), interior_used, count);
  std::printf("(report ran %.1f min)\n", minutes);
  return 0;
}
