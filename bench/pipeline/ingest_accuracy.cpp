// Counting accuracy against phantom truth and ingest throughput (issue 7, "Measured").
//
//   pipeline_ingest_accuracy [--atlas FILE] [--section N] [--images N] [--db FILE]
//                         [--first-seed S] [--deformation-weight W]
// (image i is mouse S + i, gene 1 + i; W sets FitOptions::deformation_weight)
//
// Generates N phantom images (2000 x 3500 pixels at 3.3 µm, default artefacts) of one
// section, ingests them with the real processor on 2 workers, and compares each stored
// level-5 grid with the phantom's true per-quad counts:
// - per mesh level 0..5, the median over quads with >= 5 true cells of the relative
//   count error sum_l |est_l - true_l| / true_total (l = high, medium, low, none), and the
//   same per expression level over quads with >= 5 true cells of that level; for the stored
//   counts and, to tell the fit's part from the image analysis's, for the true cells in
//   the fitted mesh and for the analysis's cells and none estimate in the true mesh;
// - per region, the relative error of the total cell count and of the expressing cells;
// - the floor of any "none" estimate from density x area: the truth's own non-expressing
//   cells against the ideal estimate (each region's true density x the true tissue area of
//   the true quad - the true expressing cells), per level over quads with >= 5 true none.
// Prints images per minute and database bytes per gene image.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/large_buffers.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/cells.h"
#include "geneatlas/phantom/phantom.h"
#include "geneatlas/pipeline/ingest.h"
#include "geneatlas/pipeline/processor.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::pipeline {
namespace {

using namespace store;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

constexpr std::array<double, 5> kShiftsUm = {0, 3, 6, 12, 25};

struct Errors {
  std::array<std::vector<double>, kFineLevel + 1> total;                      // per mesh level
  std::array<std::array<std::vector<double>, kNumLevels>, kFineLevel + 1> by_level;
  std::map<int, std::pair<double, double>> region_cells;       // region -> (est, true), all cells
  std::map<int, std::pair<double, double>> region_expressing;  // same, high + medium + low
  std::array<std::pair<double, double>, kNumLevels> level_totals{};  // whole images: (est, true)
};

void compare(const CountGrid& estimate, const std::vector<std::array<int, 4>>& truth, const atlas::Atlas& section,
             Errors& errors) {
  CountGrid true_grid{kFineLevel, std::vector<CellCounts>(truth.size())};
  for (std::size_t q = 0; q < truth.size(); ++q)
    for (int l = 0; l < kNumLevels; ++l) true_grid.quads[q][l] = static_cast<std::uint32_t>(truth[q][l]);
  for (int level = 0; level <= kFineLevel; ++level) {
    const CountGrid e = coarsen(estimate, level), t = coarsen(true_grid, level);
    for (int q = 0; q < t.num_quads(); ++q) {
      const double n = static_cast<double>(total(t.quads[q]));
      if (n >= 5) {
        double diff = 0;
        for (int l = 0; l < kNumLevels; ++l) diff += std::abs(double(e.quads[q][l]) - t.quads[q][l]);
        errors.total[level].push_back(diff / n);
      }
      for (int l = 0; l < kNumLevels; ++l)
        if (t.quads[q][l] >= 5)
          errors.by_level[level][l].push_back(std::abs(double(e.quads[q][l]) - t.quads[q][l]) / t.quads[q][l]);
    }
  }
  for (std::size_t q = 0; q < truth.size(); ++q)
    for (int l = 0; l < kNumLevels; ++l) {
      errors.level_totals[l].first += estimate.quads[q][l];
      errors.level_totals[l].second += true_grid.quads[q][l];
    }
  const int per_level0 = 1 << (2 * kFineLevel);
  for (std::size_t q = 0; q < truth.size(); ++q) {
    const int region = section.mesh.quad_regions[q / per_level0];
    auto& all = errors.region_cells[region];
    auto& expressing = errors.region_expressing[region];
    all.first += static_cast<double>(total(estimate.quads[q]));
    all.second += static_cast<double>(total(true_grid.quads[q]));
    expressing.first += estimate.quads[q][0] + estimate.quads[q][1] + estimate.quads[q][2];
    expressing.second += true_grid.quads[q][0] + true_grid.quads[q][1] + true_grid.quads[q][2];
  }
}

// What the ideal "none" estimator needs of one phantom: the tissue area of each true
// level-5 quad (the phantom's mask) and its true counts.
struct NoneTruth {
  std::vector<double> tissue_area_um2;
  std::vector<std::array<int, 4>> counts;
};

NoneTruth none_truth(const phantom::Phantom& p, const subdiv::Hierarchy& hierarchy) {
  const Positions m0 = viz::to_pixels(p.truth.m0_deformed_um, p.truth.pixel_map);
  const Positions fine = hierarchy.positions(m0, kFineLevel);
  // The phantom's pixel (i, j) is centred at (i + 0.5, j + 0.5), the counter's at (i, j).
  const image::CellCounter tissue(p.mask, {}, p.truth.pixel_size_um, 0);
  NoneTruth out{std::vector<double>(p.truth.quad_counts.size()), p.truth.quad_counts};
  for (std::size_t q = 0; q < out.counts.size(); ++q) {
    const auto corners = hierarchy.quad_corners(fine, kFineLevel, static_cast<int>(q));
    Positions polygon(4, 2);
    for (int i = 0; i < 4; ++i) polygon.row(i) = (corners[i] - Vec2(0.5, 0.5)).transpose();
    out.tissue_area_um2[q] = tissue.tissue_area_um2(polygon);
  }
  return out;
}

// Median relative error of the ideal none estimate per level, over quads with >= 5 true
// none cells. `density_of_region(region)` in cells per µm².
std::array<double, kFineLevel + 1> ideal_none_error(const std::vector<NoneTruth>& truths, const atlas::Atlas& section,
                                                    const std::function<double(int)>& density_of_region) {
  std::array<std::vector<double>, kFineLevel + 1> errors;
  const int per_level0 = 1 << (2 * kFineLevel);
  for (const NoneTruth& t : truths) {
    for (int level = 0; level <= kFineLevel; ++level) {
      const int shift = 2 * (kFineLevel - level);  // quad-tree order: the ancestor is q >> shift
      std::vector<double> estimate(t.counts.size() >> shift), truth(t.counts.size() >> shift);
      for (std::size_t q = 0; q < t.counts.size(); ++q) {
        const auto& c = t.counts[q];
        const double expected = density_of_region(section.mesh.quad_regions[q / per_level0]) * t.tissue_area_um2[q];
        estimate[q >> shift] += std::max(0.0, expected - c[0] - c[1] - c[2]);
        truth[q >> shift] += c[3];
      }
      for (std::size_t q = 0; q < truth.size(); ++q)
        if (truth[q] >= 5) errors[level].push_back(std::abs(estimate[q] - truth[q]) / truth[q]);
    }
  }
  std::array<double, kFineLevel + 1> medians{};
  for (int level = 0; level <= kFineLevel; ++level) medians[level] = median(errors[level]);
  return medians;
}

int run(int argc, char** argv) {
  std::string atlas_file, db_file = (std::filesystem::temp_directory_path() / "geneatlas_accuracy.db").string();
  int section_number = 0, images = 8;
  std::uint64_t first_seed = 1000;
  ProcessorOptions processing;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--atlas") atlas_file = value;
    else if (key == "--section") section_number = std::stoi(value);
    else if (key == "--images") images = std::stoi(value);
    else if (key == "--first-seed") first_seed = std::stoull(value);
    else if (key == "--db") db_file = value;
    else if (key == "--deformation-weight") processing.fit.deformation_weight = std::stod(value);
    else throw Error("unknown option " + key);
  }
  const std::vector<atlas::Atlas> set = atlas::atlas_set_or_default(atlas_file);
  atlas::Atlas section = set.front();
  for (const auto& a : set)
    if (a.section == section_number) section = a;
  std::fprintf(stderr, "section %d (%s): %d level-0 quads\n", section.section, section.name.c_str(), section.mesh.num_quads());

  const phantom::PhantomGenerator generator(section, kFineLevel);
  const auto dir = std::filesystem::path(db_file).parent_path() / "geneatlas_accuracy_images";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::filesystem::remove(db_file);
  std::vector<IngestJob> jobs;
  std::map<std::string, phantom::PhantomTruth> truths;
  std::vector<NoneTruth> none_truths;
  // The analysis's cells and none estimate counted in the true mesh, and in the true mesh
  // moved by kShiftsUm[i] along x: how close a fit must come for the per-quad counts to hold.
  std::array<Errors, kShiftsUm.size()> true_mesh;
  std::array<double, 3> tissue_px{};  // phantom tissue, found but not tissue, tissue not found
  const subdiv::Hierarchy hierarchy(section.mesh, kFineLevel);
  const auto generate_start = std::chrono::steady_clock::now();
  for (int i = 0; i < images; ++i) {
    phantom::PhantomOptions options;
    options.seed = first_seed + i;
    options.gene_seed = 1 + i;
    options.artefacts = phantom::Artefacts::random(options.seed);
    options.artefacts.bad = false;
    phantom::Phantom p = generator.generate(options);
    const std::string gene = fmt::format("gene{:04d}", i + 1);
    const auto file = dir / (gene + ".png");
    cv::imwrite(file.string(), p.image);
    if (i == 0) std::fprintf(stderr, "images %d x %d pixels\n", p.image.cols, p.image.rows);
    none_truths.push_back(none_truth(p, hierarchy));
    {
      // The none estimate is density x the analysis's tissue area: how that tissue
      // compares with the phantom's (the analysis's pixel (i, j) is the phantom's).
      const image::ImageAnalysis analysis = image::analyze_image(p.image);
      const cv::Mat& tissue = analysis.segmentation.tissue;
      const Positions true_m0 = viz::to_pixels(p.truth.m0_deformed_um, p.truth.pixel_map);
      for (std::size_t i = 0; i < kShiftsUm.size(); ++i) {
        Positions moved = true_m0;
        moved.col(0).array() += kShiftsUm[i] / p.truth.pixel_size_um;
        compare(count_analysis(analysis, hierarchy, moved, {}).counts, p.truth.quad_counts, section, true_mesh[i]);
      }
      const cv::Mat truth_mask = p.mask > 0, found = tissue > 0;
      tissue_px[0] += cv::countNonZero(truth_mask);
      tissue_px[1] += cv::countNonZero(found & ~truth_mask);
      tissue_px[2] += cv::countNonZero(truth_mask & ~found);
    }
    truths[gene] = std::move(p.truth);
    jobs.push_back({file, gene, section.section});
  }
  std::fprintf(stderr, "generated %d phantoms in %.1f s\n", images,
               std::chrono::duration<double>(std::chrono::steady_clock::now() - generate_start).count());

  auto opened = std::make_unique<Database>(Database::open(db_file, OpenMode::read_write));
  Database& db = *opened;
  db.add_section(section);
  const IngestSummary summary = ingest(db, jobs, make_image_processor({section}, processing), {2, stderr});
  std::printf("%s", format_summary(summary, db.status_counts()).c_str());

  // `errors`: the stored counts. `fit_only`: the true cells (positions and levels) counted
  // into the fitted mesh, so detection errors drop out and what remains is the fit's and
  // the point location's.
  // `well_fitted`: the stored counts of the images whose fitted M0 lies within 30 µm
  // (median over vertices) of the true one, separating fit failures from the rest.
  Errors errors, fit_only, well_fitted;
  std::vector<double> fit_offsets_um;
  for (const ImageRecord& r : db.images()) {
    if (r.status == ImageStatus::failed) continue;
    const phantom::PhantomTruth& truth = truths.at(r.gene);
    compare(db.image_counts(r.id, kFineLevel), truth.quad_counts, section, errors);
    Positions fitted(section.mesh.num_vertices(), 2);
    for (int v = 0; v < fitted.rows(); ++v)
      fitted.row(v) << r.fit.at("vertices")[v][0].get<double>(), r.fit.at("vertices")[v][1].get<double>();
    std::vector<LocatedCell> cells;
    for (const phantom::Cell& c : truth.cells)
      cells.push_back({c.pixel, static_cast<ExpressionLevel>(3 - static_cast<int>(c.level))});
    const Positions true_m0 = viz::to_pixels(truth.m0_deformed_um, truth.pixel_map);
    std::vector<double> offsets;
    for (int v = 0; v < fitted.rows(); ++v) offsets.push_back((fitted.row(v) - true_m0.row(v)).norm() * truth.pixel_size_um);
    fit_offsets_um.push_back(median(offsets));
    if (fit_offsets_um.back() <= 30) compare(db.image_counts(r.id, kFineLevel), truth.quad_counts, section, well_fitted);
    QuadCounting located = count_cells(hierarchy.level(kFineLevel), kFineLevel, hierarchy.positions(fitted, kFineLevel), cells,
                                       [](const std::array<Vec2, 4>&) { return 0.0; }, 0);
    located.counts.level = kFineLevel;
    compare(located.counts, truth.quad_counts, section, fit_only);
  }
  for (const auto& [title, e] : {std::pair<const char*, const Errors&>{"stored counts", errors},
                                  std::pair<const char*, const Errors&>{"true cells in the fitted mesh", fit_only},
                                  std::pair<const char*, const Errors&>{"analysis in the true mesh (all images)", true_mesh[0]},
                                  std::pair<const char*, const Errors&>{"stored counts, well-fitted images", well_fitted}}) {
    std::printf("\nper-quad count error, %s (median over quads with >= 5 true cells)\n", title);
    std::printf("level  quads     all    high  medium     low    none\n");
    for (int level = 0; level <= kFineLevel; ++level) {
      std::printf("%5d %6zu  %5.1f%%", level, e.total[level].size(), 100 * median(e.total[level]));
      for (int l = 0; l < kNumLevels; ++l) std::printf("  %5.1f%%", 100 * median(e.by_level[level][l]));
      std::printf("\n");
    }
  }
  std::printf("\nper-quad count error, all four counts, analysis in the true mesh moved along x\n"
              "shift µm   level 0      1      2      3      4      5\n");
  for (std::size_t i = 0; i < kShiftsUm.size(); ++i) {
    std::printf("%8.0f  ", kShiftsUm[i]);
    for (int level = 0; level <= kFineLevel; ++level) std::printf(" %5.1f%%", 100 * median(true_mesh[i].total[level]));
    std::printf("\n");
  }
  // Each region's true density: its true cells over its true tissue area, all images.
  std::map<int, std::pair<double, double>> region_cells_area;
  const int per_level0 = 1 << (2 * kFineLevel);
  for (const NoneTruth& t : none_truths)
    for (std::size_t q = 0; q < t.counts.size(); ++q) {
      auto& [cells, area] = region_cells_area[section.mesh.quad_regions[q / per_level0]];
      cells += t.counts[q][0] + t.counts[q][1] + t.counts[q][2] + t.counts[q][3];
      area += t.tissue_area_um2[q];
    }
  const auto region_density = [&](int region) {
    const auto& [cells, area] = region_cells_area.at(region);
    return area > 0 ? cells / area : 0.0;
  };
  const double uniform_density = image::CellOptions{}.density_per_mm2 * 1e-6;
  const auto floor_regional = ideal_none_error(none_truths, section, region_density);
  const auto floor_uniform = ideal_none_error(none_truths, section, [&](int) { return uniform_density; });
  std::printf("\nideal none estimate (true expressing cells, true quads, true tissue area) vs the true none,\n"
              "median over quads with >= 5 true none cells: the floor of any density x area estimate\n");
  std::printf("level  each region's true density  uniform %.0f / mm2\n", uniform_density * 1e6);
  for (int level = 0; level <= kFineLevel; ++level)
    std::printf("%5d  %25.1f%%  %17.1f%%\n", level, 100 * floor_regional[level], 100 * floor_uniform[level]);

  std::printf("\nanalysis tissue vs the phantom's: %+.1f%% extra, %.1f%% missed (of the true tissue area)\n",
              100 * tissue_px[1] / tissue_px[0], 100 * tissue_px[2] / tissue_px[0]);

  std::printf("\nfitted M0 vertex offset from the truth (median per image, µm):");
  int good = 0;
  for (double o : fit_offsets_um) {
    std::printf(" %.0f", o);
    good += o <= 30;
  }
  std::printf("\n%d of %zu images within 30 µm\n", good, fit_offsets_um.size());
  std::printf("\nwhole-image cells per level, est / true:");
  for (int l = 0; l < kNumLevels; ++l)
    std::printf("  %s %.0f / %.0f", level_name(static_cast<ExpressionLevel>(l)), errors.level_totals[l].first,
                errors.level_totals[l].second);
  std::printf("\n");
  std::printf("\nper-region totals (all images): cells est/true, expressing est/true; all true cells in the fitted mesh\n");
  double worst_all = 0, worst_expressing = 0;
  for (const auto& [region, cells] : errors.region_cells) {
    const auto& expressing = errors.region_expressing.at(region);
    const double e_all = cells.second > 0 ? cells.first / cells.second - 1 : 0;
    const double e_expr = expressing.second > 0 ? expressing.first / expressing.second - 1 : 0;
    std::string acronym;
    for (const auto& r : section.regions)
      if (r.id == region) acronym = r.acronym;
    const auto& located = fit_only.region_cells.at(region);
    const double e_fit = located.second > 0 ? located.first / located.second - 1 : 0;
    std::printf("  %-10s %9.0f / %9.0f (%+5.1f%%)   %8.0f / %8.0f (%+5.1f%%)   %+5.1f%%\n", acronym.c_str(), cells.first,
                cells.second, 100 * e_all, expressing.first, expressing.second, 100 * e_expr, 100 * e_fit);
    if (cells.second >= 1000) worst_all = std::max(worst_all, std::abs(e_all));
    if (expressing.second >= 1000) worst_expressing = std::max(worst_expressing, std::abs(e_expr));
  }
  std::printf("worst region error (regions with >= 1000 true cells): all %.1f%%, expressing %.1f%%\n", 100 * worst_all,
              100 * worst_expressing);
  opened.reset();  // closing checkpoints the WAL into the file
  const auto db_bytes = std::filesystem::file_size(db_file);
  std::printf("throughput %.1f images/min on 2 workers; database %.0f bytes per image\n", summary.images_per_minute(),
              double(db_bytes) / std::max(1, summary.processed()));
  return 0;
}

}  // namespace
}  // namespace geneatlas::pipeline

int main(int argc, char** argv) {
  geneatlas::keep_large_buffers_in_the_heap();  // as `geneatlas ingest` runs
  try {
    return geneatlas::pipeline::run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pipeline_ingest_accuracy: %s\n", e.what());
    return 1;
  }
}
