#include "geneatlas/fit/fitter.h"

#include <random>

#include <gtest/gtest.h>

#include "fit/synthetic.h"
#include "geneatlas/atlas/embedded.h"
#include "support/shapes.h"
#include "geneatlas/core/error.h"
#include "geneatlas/fit/output.h"

namespace geneatlas::fit {
namespace {

constexpr int kRegions = 4;

struct Warped {
  atlas::Atlas atlas = test::egg_atlas(12, 8);
  test::SyntheticCase synthetic =
      test::make_case(atlas, test::pose(20, 12, false, Vec2(550, 400)), 25.0, cv::Size(1100, 800));
};

const Warped& warped() {
  static const Warped w;
  return w;
}

// Every level-k triangle keeps the orientation it has in the atlas (after the affine map).
bool keeps_orientation(const Fitter& fitter, const FitResult& result) {
  const int k = result.level;
  const subdiv::Level& level = fitter.hierarchy().level(k);
  const Positions atlas_level = fitter.hierarchy().positions(fitter.atlas().mesh.vertices, k);
  const Positions fitted = fitter.level_positions(result);
  const double orientation = result.affine.linear.determinant() < 0 ? -1 : 1;
  for (const mesh::Quad& q : level.quads)
    for (const auto& t : {std::array<int, 3>{q[0], q[1], q[2]}, std::array<int, 3>{q[0], q[2], q[3]}}) {
      auto corner = [&](const Positions& p, int i) { return Vec2(p.row(t[i]).transpose()); };
      const double before = cross(corner(atlas_level, 0), corner(atlas_level, 1), corner(atlas_level, 2));
      const double after = cross(corner(fitted, 0), corner(fitted, 1), corner(fitted, 2));
      if (before * after * orientation <= 0) return false;
    }
  return true;
}

TEST(Fitter, LocalFitBringsTheErrorNearZeroAndTheRegionsOntoTheTruth) {
  const Fitter fitter(warped().atlas);
  const FitResult result = fitter.fit(warped().synthetic.image);
  FitOptions affine_only;
  affine_only.local_fit = false;
  const Fitter aligner(warped().atlas, affine_only);
  const FitResult aligned = aligner.fit(warped().synthetic.image);

  const double dice_affine = test::mean_dice(label_image(aligner, aligned), warped().synthetic.true_labels, kRegions);
  const double dice = test::mean_dice(label_image(fitter, result), warped().synthetic.true_labels, kRegions);
  std::printf("affine error %.4f -> fit error %.4f in %d iterations; mean Dice %.4f -> %.4f\n", result.error_affine,
              result.error, result.iterations, dice_affine, dice);
  EXPECT_GT(result.error_affine, 0.03);  // the warp is not affine
  EXPECT_LT(result.error, 0.015);
  EXPECT_LT(result.error, result.error_affine / 3);
  EXPECT_GT(dice, 0.95);
  EXPECT_GT(dice, dice_affine);
  for (int r = 1; r <= kRegions; ++r)
    EXPECT_GT(viz::dice(label_image(fitter, result), warped().synthetic.true_labels, r), 0.9) << r;
  EXPECT_FALSE(result.flagged) << (result.reasons.empty() ? "" : result.reasons[0]);
  EXPECT_TRUE(keeps_orientation(fitter, result));
  // The operator precomputed in the atlas frame, rescaled by 1/det^2, equals eq. 2 built
  // on the aligned mesh in pixels.
  const int k = result.level;
  const Positions aligned_level = aligner.level_positions(aligned);
  const double direct = deformation_energy(deformation_operator(fitter.hierarchy().level(k), aligned_level),
                                           fitter.level_positions(result), k);
  EXPECT_GT(direct, 0);
  EXPECT_NEAR(fitter.deformation_energy(result), direct, 1e-9 * direct);
  EXPECT_NEAR(aligner.deformation_energy(aligned), 0, 1e-12);
}

TEST(Fitter, FitsTheDefaultAtlasSection) {
  const atlas::Atlas& section = atlas::default_section(6);
  const test::SyntheticCase c = test::make_case(
      section, test::pose(-12, 12, false, Vec2(650, 400), test::bounding_box_centre(section)), 15.0, cv::Size(1300, 800));
  const Fitter fitter(section);
  const FitResult result = fitter.fit(c.image);
  const int regions = static_cast<int>(section.regions.size());
  const double dice = test::mean_dice(label_image(fitter, result), c.true_labels, regions);
  std::printf("default section 6 (%d quads, %d regions): error %.4f -> %.4f, mean Dice %.4f\n",
              section.mesh.num_quads(), regions, result.error_affine, result.error, dice);
  EXPECT_LT(result.error, 0.015);
  EXPECT_LT(result.error, result.error_affine / 2);
  EXPECT_GT(dice, 0.9);
  EXPECT_FALSE(result.flagged) << (result.reasons.empty() ? "" : result.reasons[0]);
  EXPECT_TRUE(keeps_orientation(fitter, result));
  // FIT.json names the section's plane and its index in the CCFv3 volume (docs/atlas.md).
  const nlohmann::json json = to_json(result);
  EXPECT_EQ(json["plane"], "sagittal");
  EXPECT_EQ(json["plane_index"], 176);
}

TEST(Fitter, NoisyBoundaryPointsStillFit) {
  const atlas::Atlas& egg = warped().atlas;
  const test::SyntheticCase noisy =
      test::make_case(egg, test::pose(-10, 12, true, Vec2(550, 400)), 20.0, cv::Size(1100, 800), 5, 1.5, 3);
  const FitResult result = fit_atlas(egg, noisy.image);
  std::printf("noisy: affine error %.4f -> fit error %.4f\n", result.error_affine, result.error);
  EXPECT_LT(result.error, 0.02);
  EXPECT_LT(result.error, result.error_affine / 2);
}

TEST(Fitter, FitsBoundaryPointsTracedFromTheMask) {
  // Points and normals from the mask's pixel contour, as an image analysis finds them.
  test::SyntheticCase traced = warped().synthetic;
  test::contour_boundary(traced.image.tissue_mask, traced.image.boundary_points, traced.image.boundary_normals);
  ASSERT_GT(traced.image.boundary_points.rows(), 1000);
  const Fitter fitter(warped().atlas);
  const FitResult result = fitter.fit(traced.image);
  const double dice = test::mean_dice(label_image(fitter, result), traced.true_labels, kRegions);
  std::printf("traced contour (%ld points): error %.4f -> %.4f, mean Dice %.4f\n",
              static_cast<long>(traced.image.boundary_points.rows()), result.error_affine, result.error, dice);
  EXPECT_LT(result.error, 0.015);
  EXPECT_GT(dice, 0.95);
}

TEST(Fitter, InternalEdgeTermPullsTheInternalCreasesOntoTheirEdges) {
  FitOptions with_edges;
  with_edges.internal_weight = 1.0;
  const Fitter plain(warped().atlas), internal(warped().atlas, with_edges);
  const FitResult a = plain.fit(warped().synthetic.image), b = internal.fit(warped().synthetic.image);
  const double dice_plain = test::mean_dice(label_image(plain, a), warped().synthetic.true_labels, kRegions);
  const double dice_internal = test::mean_dice(label_image(internal, b), warped().synthetic.true_labels, kRegions);
  std::printf("mean Dice without internal edges %.4f, with %.4f; error %.4f, %.4f\n", dice_plain, dice_internal,
              a.error, b.error);
  EXPECT_GT(dice_internal, dice_plain + 0.01);
  EXPECT_GT(dice_internal, 0.98);
  EXPECT_LT(b.error, 0.015);
}

TEST(Fitter, PrecomputedFitterGivesTheOneShotResultForEveryImage) {
  const Fitter fitter(warped().atlas);
  const test::SyntheticCase other =
      test::make_case(warped().atlas, test::pose(-40, 11, false, Vec2(550, 420)), 15.0, cv::Size(1100, 800));
  for (const test::SyntheticCase* c : {&warped().synthetic, &other}) {
    const FitResult reused = fitter.fit(c->image);
    const FitResult once = fit_atlas(warped().atlas, c->image);
    EXPECT_LT((reused.vertices - once.vertices).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_EQ(reused.error, once.error);
  }
}

TEST(Fitter, GarbageBoundaryPointsNeverFoldTheMesh) {
  test::SyntheticCase bad = warped().synthetic;
  std::mt19937 random(11);
  std::uniform_real_distribution<double> x(0, 1100), y(0, 800), angle(0, 2 * M_PI);
  for (Eigen::Index j = 0; j < bad.image.boundary_points.rows(); ++j) {
    const double a = angle(random);
    bad.image.boundary_points.row(j) << x(random), y(random);
    bad.image.boundary_normals.row(j) << std::cos(a), std::sin(a);
  }
  FitOptions weak;
  weak.deformation_weight = 1e-6;  // invite folds
  const Fitter fitter(warped().atlas, weak);
  const FitResult result = fitter.fit(bad.image);
  EXPECT_TRUE(keeps_orientation(fitter, result));
  EXPECT_TRUE(result.vertices.allFinite());
  std::printf("garbage points: deformation weight %g -> %g, flagged %d\n", weak.deformation_weight,
              result.deformation_weight, result.flagged);
  // The guard was exercised: the weight was raised, or the fit stopped or was rejected.
  EXPECT_TRUE(result.deformation_weight > weak.deformation_weight || result.flagged);
}

TEST(Fitter, GarbageMaskIsFlagged) {
  test::SyntheticCase bad = warped().synthetic;
  cv::Mat noise(bad.image.tissue_mask.size(), CV_8U);
  cv::randu(noise, 0, 2);
  bad.image.tissue_mask = noise;
  const Fitter fitter(warped().atlas);
  const FitResult result = fitter.fit(bad.image);
  EXPECT_TRUE(result.flagged);
  ASSERT_FALSE(result.reasons.empty());
  EXPECT_GT(result.error, 0.08);
  EXPECT_TRUE(keeps_orientation(fitter, result));
}

TEST(Fitter, HalfABrainIsFlagged) {
  test::SyntheticCase half = warped().synthetic;
  half.image.tissue_mask = half.image.tissue_mask.clone();
  half.image.tissue_mask(cv::Rect(550, 0, 550, 800)).setTo(0);
  test::contour_boundary(half.image.tissue_mask, half.image.boundary_points, half.image.boundary_normals);
  const FitResult result = fit_atlas(warped().atlas, half.image);
  std::printf("half a brain: error %.4f -> %.4f, flagged %d\n", result.error_affine, result.error, result.flagged);
  for (const std::string& reason : result.reasons) std::printf("  %s\n", reason.c_str());
  EXPECT_TRUE(result.flagged);
  EXPECT_GE(result.reasons.size(), 2u);  // the affine error and the stretch, at least
}

TEST(Fitter, AffineRefinementFitsTheOutlineBetterThanPcaAlone) {
  // The warp moves the moments, so the PCA map is off; the robust point-to-line affine fit
  // of the outline to the boundary points brings the affine error down, and keeps the
  // candidate the PCA error picks (a wrong one would be far worse than either).
  FitOptions pca_only, refined;
  pca_only.local_fit = refined.local_fit = false;
  pca_only.affine_iterations = 0;
  const FitResult a = Fitter(warped().atlas, pca_only).fit(warped().synthetic.image);
  const FitResult b = Fitter(warped().atlas, refined).fit(warped().synthetic.image);
  std::printf("affine error: PCA %.4f, refined %.4f\n", a.error_affine, b.error_affine);
  EXPECT_LT(b.error_affine, a.error_affine - 0.005);
  EXPECT_GT(a.affine.linear.determinant() * b.affine.linear.determinant(), 0);
  EXPECT_LT((b.affine.linear - a.affine.linear).norm(), 0.3 * a.affine.linear.norm());
}

TEST(Fitter, EmptyMaskAndMissingPointsAreFlaggedNotThrown) {
  test::SyntheticCase bad = warped().synthetic;
  bad.image.tissue_mask = cv::Mat(bad.image.tissue_mask.size(), CV_8U, cv::Scalar(0));  // new pixels: the copy shares them
  const FitResult empty = fit_atlas(warped().atlas, bad.image);
  EXPECT_TRUE(empty.flagged);
  EXPECT_EQ(empty.error, 1.0);

  test::SyntheticCase no_points = warped().synthetic;
  no_points.image.boundary_points.resize(0, 2);
  no_points.image.boundary_normals.resize(0, 2);
  const FitResult affine_only = fit_atlas(warped().atlas, no_points.image);
  EXPECT_TRUE(affine_only.flagged);
  EXPECT_EQ(affine_only.error, affine_only.error_affine);

  test::SyntheticCase malformed = warped().synthetic;
  malformed.image.boundary_normals.resize(3, 2);
  EXPECT_THROW(fit_atlas(warped().atlas, malformed.image), Error);
}

TEST(Fitter, WrongPixelSizeIsFlagged) {
  test::SyntheticCase c = warped().synthetic;
  c.image.pixel_size_um *= 3;
  const FitResult result = fit_atlas(warped().atlas, c.image);
  EXPECT_TRUE(result.flagged);
}

TEST(Fitter, OutlineLeavesHolesInTheMeshFilled) {
  // A 6 x 4 grid without quad (2, 1): the hole's edges are a closed crease curve.
  mesh::QuadMesh m = test::grid(6, 4);
  const int hole = 1 * 6 + 2;
  const mesh::Quad removed = m.quads[hole];
  m.quads.erase(m.quads.begin() + hole);
  m.quad_regions.erase(m.quad_regions.begin() + hole);
  for (int i = 0; i < 4; ++i) m.crease_edges.push_back({removed[i], removed[(i + 1) % 4]});
  m.vertices *= 1000.0;  // µm
  const Fitter fitter(test::as_atlas(m));
  const subdiv::Hierarchy& h = fitter.hierarchy();
  ASSERT_EQ(outline_loops(h, fitter.curves(), fitter.options().level).size(), 2u);
  FitResult placed;
  placed.level = fitter.options().level;
  placed.image_size = cv::Size(700, 500);
  placed.affine = test::pose(0, 10, false, Vec2(50, 450));
  placed.vertices = viz::to_pixels(m.vertices, placed.affine);
  const cv::Mat outline = fitter.outline_mask(placed);
  EXPECT_EQ(outline.at<std::uint8_t>(450 - 150, 50 + 250), 255);  // the hole's centre, (2.5, 1.5) mm
  EXPECT_EQ(outline.at<std::uint8_t>(450 - 150, 50 + 650), 0);    // outside
}

TEST(FitBestSection, PicksTheSectionTheImageCameFrom) {
  std::vector<Fitter> fitters;
  for (int section = 1; section <= 3; ++section) {
    atlas::Atlas a = test::egg_atlas(12, 8, 5000, 2800, 0.3 * (section - 1));  // the image's is 0.3
    a.section = section;
    fitters.emplace_back(std::move(a));
  }
  const SectionChoice choice = fit_best_section(fitters, warped().synthetic.image);
  EXPECT_EQ(choice.best_index, 1u);
  EXPECT_EQ(choice.best.section, 2);
  EXPECT_GT(choice.margin, 0);
  EXPECT_GT(choice.margin, 0.01);
  EXPECT_EQ(choice.errors.size(), 3u);
  ASSERT_TRUE(choice.errors[1].has_value());
  EXPECT_LT(*choice.errors[1], 0.015);
}

TEST(FitBestSection, ScreensEverySectionAndFitsOnlyTheBestRanked) {
  std::vector<Fitter> fitters;
  for (int section = 1; section <= 6; ++section) {
    atlas::Atlas a = test::egg_atlas(12, 8, 5000, 2800, 0.1 * (section - 1));  // the image's is 0.3: section 4
    a.section = section;
    fitters.emplace_back(std::move(a));
  }
  const SectionChoice choice =
      fit_best_section(fitters, warped().synthetic.image, {.aligned_sections = 2, .screen_width_px = 500});
  EXPECT_EQ(choice.best.section, 4);
  EXPECT_EQ(std::count(choice.aligned_in_full.begin(), choice.aligned_in_full.end(), true), 2);
  EXPECT_TRUE(choice.aligned_in_full[3]);
  EXPECT_EQ(std::count_if(choice.errors.begin(), choice.errors.end(), [](const auto& e) { return e.has_value(); }), 1)
      << "only the chosen section is fitted in full";
  ASSERT_TRUE(choice.errors[3].has_value());
  EXPECT_LT(*choice.errors[3], 0.015);
  EXPECT_GT(choice.margin, 0);
  EXPECT_GT(choice.screening_ms, 0);
  // The screening ranks by the affine error of the scaled-down image: far sections stay far.
  EXPECT_GT(choice.affine_errors[0], choice.affine_errors[3]);
}

// A section three times the tissue's size breaks the scale rule by far more than the
// screening's slack: it is not screened (its affine error stays 1) and cannot be chosen.
// When every section is that far off, all are screened as before.
TEST(FitBestSection, SkipsSectionsWhosePcaScaleIsFarOff) {
  std::vector<Fitter> fitters;
  for (int section = 1; section <= 4; ++section) {
    const double size = section == 2 ? 3 : 1;  // section 2 three times too large
    atlas::Atlas a = test::egg_atlas(12, 8, 5000 * size, 2800 * size, section == 4 ? 0.3 : 0.0);
    a.section = section;
    fitters.emplace_back(std::move(a));
  }
  const SectionChoice choice =
      fit_best_section(fitters, warped().synthetic.image, {.aligned_sections = 2, .screen_width_px = 500});
  EXPECT_EQ(choice.best.section, 4);
  EXPECT_EQ(choice.affine_errors[1], 1.0) << "section 2 was screened";
  EXPECT_FALSE(choice.aligned_in_full[1]);
  for (std::size_t i : {0u, 2u, 3u}) EXPECT_LT(choice.affine_errors[i], 1.0) << "section " << i + 1;

  std::vector<Fitter> all_far;
  for (int section = 1; section <= 3; ++section) {
    atlas::Atlas a = test::egg_atlas(12, 8, 15000, 8400, 0.1 * section);
    a.section = section;
    all_far.emplace_back(std::move(a));
  }
  const SectionChoice far = fit_best_section(all_far, warped().synthetic.image, {.aligned_sections = 1, .screen_width_px = 500});
  for (double error : far.affine_errors) EXPECT_LT(error, 1.0);
  EXPECT_TRUE(far.best.flagged);
}

// The quick alignment of the screening refines 6 of a round outline's 28 candidate poses,
// those nearest before refinement: on a turned, mirrored coronal section it finds the pose
// that refining all 28 finds.
TEST(Fitter, TheNearestCandidatesRefineToThePoseAllCandidatesFind) {
  const atlas::Atlas& section = atlas::default_section(113);
  const test::SyntheticCase c = test::make_case(
      section, test::pose(160, 12, true, Vec2(650, 450), test::bounding_box_centre(section)), 12.0, cv::Size(1300, 900));
  const Fitter fitter(section);
  const FitResult all = fitter.align(c.image, 3);
  const FitResult nearest = fitter.align(c.image, 3, 6);
  EXPECT_LT(nearest.error_affine, 0.05);
  EXPECT_NEAR(nearest.error_affine, all.error_affine, 0.005);
  EXPECT_TRUE(nearest.affine.linear.isApprox(all.affine.linear, 0.05));
}

TEST(ScaledFitImage, ShrinksTheMaskAndThinsThePoints) {
  const FitImage& image = warped().synthetic.image;
  const FitImage half = scaled_fit_image(image, 0.5);
  EXPECT_EQ(half.tissue_mask.cols, image.tissue_mask.cols / 2);
  EXPECT_NEAR(cv::countNonZero(half.tissue_mask) * 4.0 / cv::countNonZero(image.tissue_mask), 1.0, 0.01);
  EXPECT_EQ(half.boundary_points.rows(), (image.boundary_points.rows() + 1) / 2);
  EXPECT_TRUE(half.boundary_points.row(1).isApprox(image.boundary_points.row(2) * 0.5));
  EXPECT_DOUBLE_EQ(half.pixel_size_um, 2 * image.pixel_size_um);
  EXPECT_EQ(half.edge_points.rows(), 0);
}

TEST(AlignmentCandidates, NearlyRoundOutlinesStartFromEveryTurn) {
  Moments round, long_one;
  round.area = long_one.area = 100;
  round.covariance << 10, 0, 0, 9;       // axis ratio 1.05
  long_one.covariance << 40, 0, 0, 10;   // axis ratio 2
  EXPECT_EQ(alignment_candidates(long_one, long_one, 1.2).size(), 4u);
  EXPECT_EQ(alignment_candidates(round, long_one, 1.2).size(), 28u);
  EXPECT_EQ(alignment_candidates(long_one, round, 1.2).size(), 28u);
  EXPECT_NEAR(axis_ratio(long_one), 2.0, 1e-12);
  // The turned candidates keep the area ratio and include mirror images.
  const std::vector<viz::PixelMap> c = alignment_candidates(round, round, 1.2);
  int mirrored = 0;
  for (std::size_t i = 4; i < c.size(); ++i) {
    EXPECT_NEAR(std::abs(c[i].linear.determinant()), 1.0, 1e-12);
    mirrored += c[i].linear.determinant() < 0;
  }
  EXPECT_EQ(mirrored, 12);
}

// A coronal section is nearly its own mirror image: whichever of a candidate and its
// mirror the alignment keeps, the regions land where they belong.
TEST(Fitter, FitsATurnedMirroredCoronalSection) {
  const atlas::Atlas& section = atlas::default_section(113);
  for (const bool mirrored : {false, true}) {
    const test::SyntheticCase c = test::make_case(
        section, test::pose(mirrored ? 160 : -25, 12, mirrored, Vec2(650, 450), test::bounding_box_centre(section)), 12.0,
        cv::Size(1300, 900));
    const Fitter fitter(section);
    const FitResult result = fitter.fit(c.image);
    const double dice = test::mean_dice(label_image(fitter, result), c.true_labels, static_cast<int>(section.regions.size()));
    std::printf("coronal section 113%s: error %.4f -> %.4f, mean Dice %.4f\n", mirrored ? " mirrored" : "",
                result.error_affine, result.error, dice);
    EXPECT_LT(result.error, 0.015);
    EXPECT_GT(dice, 0.9);
    EXPECT_FALSE(result.flagged) << (result.reasons.empty() ? "" : result.reasons[0]);
    EXPECT_EQ(result.plane, atlas::Plane::coronal);
    EXPECT_EQ(result.plane_index, section.plane_index);
  }
}

// Over the whole default set (both planes), a picture of a coronal section gets that
// section (or a neighbour, 500 um away) and a sagittal one a sagittal section.
TEST(FitBestSection, ChoosesThePlaneAndTheSectionOfTheImage) {
  std::vector<Fitter> fitters;
  for (const atlas::Atlas& a : atlas::default_atlas_set()) fitters.emplace_back(a);
  for (const int number : {6, 117}) {
    const atlas::Atlas& section = atlas::default_section(number);
    const test::SyntheticCase c = test::make_case(
        section, test::pose(15, 12, number == 117, Vec2(650, 450), test::bounding_box_centre(section)), 10.0, cv::Size(1300, 900));
    const SectionChoice choice = fit_best_section(fitters, c.image);
    std::printf("section %d: chose %d (%s), affine error %.4f, margin %.4f, screening %.0f ms\n", number, choice.best.section,
                std::string(atlas::plane_name(choice.best.plane)).c_str(), choice.best.error_affine, choice.margin,
                choice.screening_ms);
    EXPECT_EQ(choice.best.plane, section.plane) << number;
    EXPECT_LE(std::abs(choice.best.section - number), 1) << number;
  }
}

TEST(Output, LabelImageAndJsonRecord) {
  const Fitter fitter(warped().atlas);
  const FitResult result = fitter.fit(warped().synthetic.image);
  const cv::Mat labels = label_image(fitter, result);
  EXPECT_EQ(labels.type(), CV_16U);
  EXPECT_EQ(labels.size(), warped().synthetic.image.tissue_mask.size());
  double low, high;
  cv::minMaxLoc(labels, &low, &high);
  EXPECT_EQ(low, 0);
  EXPECT_EQ(high, kRegions);
  EXPECT_EQ(labels.at<std::uint16_t>(0, 0), 0);

  const nlohmann::json json = to_json(result);
  for (const char* key : {"section", "plane", "plane_index", "affine", "vertices", "error_affine", "error", "flagged",
                          "reasons", "timings_ms"})
    EXPECT_TRUE(json.contains(key)) << key;
  EXPECT_TRUE(json["plane"].is_null()) << "the egg atlas has no plane";
  EXPECT_EQ(json["vertices"].size(), static_cast<std::size_t>(warped().atlas.mesh.num_vertices()));
  EXPECT_DOUBLE_EQ(json["error"].get<double>(), result.error);

  cv::Mat gray(labels.size(), CV_8U, cv::Scalar(255));
  const cv::Mat overlay = draw_overlay(fitter, result, gray);
  EXPECT_EQ(overlay.type(), CV_8UC3);
  EXPECT_GT(cv::countNonZero(overlay.reshape(1) != 255), 1000);
}

}  // namespace
}  // namespace geneatlas::fit
