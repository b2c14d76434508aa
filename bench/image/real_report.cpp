// The image analysis measured on real Allen ISH images (issue 15, "Measured"): every crop
// of ../shared/data/allen_ish/crops scored against Allen's own expression mask, the whole
// Prox1 section's counts and analysis time, and the share of high cells in the dentate
// granule layer of the 18 sections of one Prox1 series. Prints one table per part
// (docs/image_analysis.md, "Real images").
//
// Usage: image_real_report [ALLEN_ISH_DIR]   (default ../shared/data/allen_ish beside the checkout)
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <string>
#include <vector>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/from_image.h"
#include "geneatlas/fit/output.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"
#include "real_score.h"

namespace {

using namespace geneatlas;
namespace fs = std::filesystem;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Scores every crop with and without the dense-area estimate, registered masks and raw.
void report_crops(const fs::path& directory) {
  const auto crops = image::test::read_allen_crops(directory);
  if (crops.empty()) {
    std::printf("no crops at %s\n", directory.string().c_str());
    return;
  }
  std::printf("Crops against Allen's masks (%s)\n", directory.string().c_str());
  std::printf("%-9s %-8s %6s %7s %6s %6s %8s %7s %7s %7s %7s\n", "gene", "type", "mask%",
              "offset", "cells", "estim", "per_mm2", "r", "prec", "r_peaks", "r_raw");
  std::vector<double> r, precision, r_peaks, precision_peaks, r_raw, precision_raw, seconds;
  std::vector<std::string> unexpressed;
  for (const auto& crop : crops) {
    const cv::Mat img = image::load_image(crop.image), mask = image::load_image(crop.mask);
    image::AnalysisOptions options;
    options.pixel_size_um = crop.pixel_size_um;
    const auto start = std::chrono::steady_clock::now();
    const image::ImageAnalysis a = image::analyze_image(img, options);
    seconds.push_back(seconds_since(start));
    const cv::Point offset = image::test::register_mask(img, mask);
    const auto s = image::test::score_crop(a, mask, offset);
    const auto raw = image::test::score_crop(a, mask, {0, 0});
    image::AnalysisOptions peaks_only = options;
    peaks_only.cells.dense_min_cells = 1e12;
    const auto p = image::test::score_crop(image::analyze_image(img, peaks_only), mask, offset);
    std::printf("%-9s %-8s %6.2f %3d,%-3d %6d %6d %8.1f %7.3f %7.3f %7.3f %7.3f\n",
                crop.gene.c_str(), crop.cell_type.substr(0, 8).c_str(), 100 * s.mask_fraction,
                offset.x, offset.y, s.cells, s.estimated, s.cells_per_mm2, s.block_r, s.precision,
                p.block_r, raw.block_r);
    if (s.expressed()) {
      r.push_back(s.block_r);
      precision.push_back(s.precision);
      r_peaks.push_back(p.block_r);
      precision_peaks.push_back(p.precision);
      r_raw.push_back(raw.block_r);
      precision_raw.push_back(raw.precision);
    } else {
      unexpressed.push_back(fmt::format("{} {:.1f}/mm²", crop.gene, s.cells_per_mm2));
    }
  }
  std::printf(
      "\n%zu expressed genes (mask >= 0.3%%): median block r %.3f (goal >= 0.8), median precision "
      "%.3f (goal >= 0.7)\n",
      r.size(), median(r), median(precision));
  std::printf("  peaks only (no dense-area estimate): median r %.3f, precision %.3f\n",
              median(r_peaks), median(precision_peaks));
  std::printf("  masks not registered (as shipped): median r %.3f, precision %.3f\n", median(r_raw),
              median(precision_raw));
  std::printf("unexpressed genes (goal <= 20 expressing cells per mm²):");
  for (const auto& u : unexpressed) std::printf(" %s;", u.c_str());
  std::printf("\nanalysis per crop: median %.3f s\n\n", median(seconds));
}

void report_prox1_section(const fs::path& file) {
  if (!fs::exists(file)) return;
  const cv::Mat img = image::load_image(file);
  image::AnalysisOptions options;
  options.pixel_size_um = 4.196;
  std::vector<double> seconds;
  image::ImageAnalysis a;
  for (int run = 0; run < 3; ++run) {
    const auto start = std::chrono::steady_clock::now();
    a = image::analyze_image(img, options);
    seconds.push_back(seconds_since(start));
  }
  std::printf("Prox1 whole section %s (%d x %d, 4.196 µm/px)\n", file.filename().string().c_str(),
              a.width, a.height);
  std::printf("  tissue %.2f mm², glass visible %d, quality %s\n",
              a.segmentation.tissue_area_um2 * 1e-6, a.segmentation.glass_visible,
              a.segmentation.quality.ok() ? "ok" : to_string(a.segmentation.quality.issues[0].flag));
  std::printf("  cells: high %ld, medium %ld, low %ld (%d estimated in dense areas), none ~%ld\n",
              a.counts[3], a.counts[2], a.counts[1], a.cells.estimated_cells, a.counts[0]);
  std::printf("  stain (B, G, R) %.2f %.2f %.2f, colour limit %.1f°, %d candidates off-colour\n",
              a.cells.stain[0], a.cells.stain[1], a.cells.stain[2], a.cells.stain_angle_limit_deg,
              a.cells.rejected_by_colour);
  std::printf("  analysis %.3f s (median of 3; goal <= 1 s): OD %.3f, flatten %.3f, segmentation "
              "%.3f, boundary %.3f, cells %.3f\n",
              median(seconds), a.times.optical_density, a.times.flatten, a.times.segmentation,
              a.times.boundary, a.times.cells);

  // The fit (every default section), then each region's cells per mm² of its fitted area.
  std::vector<fit::Fitter> fitters;
  for (const atlas::Atlas& section : atlas::default_atlas_set()) fitters.emplace_back(section);
  const fit::SectionChoice choice = fit::fit_best_section(fitters, fit::fit_image(a, fitters.front().options()));
  const fit::Fitter& fitter = fitters[choice.best_index];
  const cv::Mat labels = fit::label_image(fitter, choice.best);
  const auto& regions = fitter.atlas().regions;
  struct RegionCount {
    double area_mm2 = 0;
    std::array<long, 4> cells{};
  };
  std::vector<RegionCount> per_region(regions.size());
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const int label = labels.at<std::uint16_t>(y, x);
      if (label > 0 && a.segmentation.tissue.at<std::uint8_t>(y, x))
        per_region[label - 1].area_mm2 += 4.196 * 4.196 * 1e-6;
    }
  for (const auto& c : a.cells.cells) {
    const int label = labels.at<std::uint16_t>(static_cast<int>(std::lround(c.position.y())),
                                               static_cast<int>(std::lround(c.position.x())));
    if (label > 0) ++per_region[label - 1].cells[static_cast<int>(c.level)];
  }
  std::printf("  fit: section %d, error %.2f%% (affine %.2f%%)%s\n", choice.best.section,
              100 * choice.best.error, 100 * choice.best.error_affine,
              choice.best.flagged ? ", flagged" : "");
  std::printf("  %-28s %8s %7s %7s %7s %9s\n", "region", "mm²", "high", "medium", "low", "high/mm²");
  std::size_t densest = 0;
  for (std::size_t i = 0; i < regions.size(); ++i) {
    const RegionCount& r = per_region[i];
    if (r.area_mm2 <= 0) continue;
    std::printf("  %-28s %8.2f %7ld %7ld %7ld %9.1f\n", regions[i].name.substr(0, 28).c_str(),
                r.area_mm2, r.cells[3], r.cells[2], r.cells[1], r.cells[3] / r.area_mm2);
    const auto density = [&](std::size_t k) {
      return per_region[k].area_mm2 > 0 ? per_region[k].cells[3] / per_region[k].area_mm2 : 0.0;
    };
    if (density(i) > density(densest)) densest = i;
  }
  std::printf("  most high cells per mm²: %s (goal: the hippocampal region)\n\n",
              regions[densest].name.c_str());
}

// The high share among the cells of the dense areas (the granule layer where it is found).
void report_dentate_series(const fs::path& directory) {
  if (!fs::exists(directory)) return;
  std::vector<fs::path> frames;
  for (const auto& entry : fs::directory_iterator(directory))
    if (entry.path().extension() == ".png") frames.push_back(entry.path());
  std::sort(frames.begin(), frames.end());
  std::printf("Prox1 dentate crops of one series (%zu frames): high share in the dense layer\n",
              frames.size());
  std::vector<double> shares;
  for (const auto& frame : frames) {
    image::AnalysisOptions options;
    options.pixel_size_um = 4.196;
    const image::ImageAnalysis a = image::analyze_image(image::load_image(frame), options);
    const cv::Mat& dense = a.cells.dense_areas;
    int in_layer = 0, high = 0;
    for (const auto& c : a.cells.cells) {
      if (dense.empty()) break;
      const int x = std::clamp(static_cast<int>(std::lround(c.position.x())), 0, dense.cols - 1);
      const int y = std::clamp(static_cast<int>(std::lround(c.position.y())), 0, dense.rows - 1);
      if (!dense.at<std::uint8_t>(y, x)) continue;
      ++in_layer;
      high += c.level == image::CellLevel::high;
    }
    const double layer_mm2 =
        dense.empty() ? 0 : cv::countNonZero(dense) * 4.196 * 4.196 * 1e-6;
    if (in_layer >= 50) shares.push_back(high / static_cast<double>(in_layer));
    std::printf("  %s: %zu cells, dense layer %.3f mm² with %d cells, high share %s\n",
                frame.filename().string().c_str(), a.cells.cells.size(), layer_mm2, in_layer,
                in_layer >= 50 ? fmt::format("{:.3f}", high / static_cast<double>(in_layer)).c_str()
                               : "- (no granule layer found)");
  }
  if (!shares.empty())
    std::printf("  over the %zu frames with a layer: high share %.3f .. %.3f, spread %.3f (goal <= 0.1)\n",
                shares.size(), *std::min_element(shares.begin(), shares.end()),
                *std::max_element(shares.begin(), shares.end()),
                *std::max_element(shares.begin(), shares.end()) -
                    *std::min_element(shares.begin(), shares.end()));
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path root = argc > 1 ? fs::path(argv[1])
                                 : fs::path(GENEATLAS_SHARED_DATA_DIR) / "allen_ish";
  if (!fs::exists(root)) {
    std::printf("real ISH images not found at %s: nothing to report\n", root.string().c_str());
    return 0;
  }
  report_crops(root / "crops");
  report_prox1_section(root / "prox1" / "Prox1_section70.jpg");
  report_dentate_series(root / "prox1" / "dentate_crops_18_sections");
  return 0;
}
