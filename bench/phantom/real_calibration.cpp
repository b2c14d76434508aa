// Measures the real Allen ISH images (../shared/data/allen_ish) that the phantoms are
// calibrated on, and phantoms drawn like them, with the same code (ish_measure.h); prints
// every figure of docs/phantoms.md "Calibrated on real images".
//
//   phantom_real_calibration [ALLEN_DIR] [--no-real] [--phantoms N] [--save DIR]
//
// ALLEN_DIR defaults to ../shared/data/allen_ish from the repository root; without it the
// real side is skipped with a message. --phantoms N (default 6) phantom crops of each kind.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "ellipse_atlas.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/phantom/expression.h"
#include "geneatlas/phantom/phantom.h"
#include "ish_measure.h"

namespace fs = std::filesystem;
using geneatlas::bench::ImageFigures;
using geneatlas::bench::quantile_of;

namespace {

struct Sample {
  ImageFigures figures;
  std::string kind;  // "dentate granule", "Purkinje", "section"
  bool expressed = false;  // mask covers >= 0.3% of the frame
};

std::string quantiles(const std::vector<double>& v, double scale = 1, const char* format = "{:.3f}") {
  if (v.empty()) return "-";
  return fmt::format(fmt::runtime(std::string(format) + " / " + format + " / " + format), scale * quantile_of(v, 0.1),
                     scale * quantile_of(v, 0.5), scale * quantile_of(v, 0.9));
}
std::string triple(const cv::Vec3d& v) { return fmt::format("{:.3f} {:.3f} {:.3f}", v[0], v[1], v[2]); }

void print_rows(const std::vector<Sample>& samples) {
  std::cout << fmt::format("{:<22} {:>5} {:>6} {:>6} {:>6} {:>17} {:>17} {:>19} {:>6} {:>18} {:>6} {:>6} {:>7} {:>7} {:>8}\n",
                           "image", "um/px", "glass", "mask", "tissue", "stain B G R", "strong B G R",
                           "peaks q10/50/90", "bg.q99", "diam um q10/50/90", "nn.um", "tint99", "dense.t", "dense.e",
                           "dense/mm2");
  for (const Sample& s : samples) {
    const ImageFigures& f = s.figures;
    std::cout << fmt::format("{:<22} {:>5.2f} {:>6.3f} {:>6.3f} {:>6.3f} {:>17} {:>17} {:>19} {:>6.3f} {:>18} {:>6.1f} {:>6.3f} {:>7.1f} {:>7.3f} {:>8.0f}\n",
                             f.name, f.pixel_um, f.glass_fraction, f.mask_fraction, f.tissue_od,
                             triple(f.stain_direction), triple(f.strong_direction), quantiles(f.peaks, 1, "{:.2f}"),
                             quantile_of(f.background_peaks, 0.99), quantiles(f.diameters_um, 1, "{:.1f}"),
                             quantile_of(f.spacing_um, 0.5), quantile_of(f.block_excess, 0.99), f.dense_thickness_um,
                             f.dense_excess, f.dense_cells_per_mm2);
  }
}

// Pooled figures over a set of samples (the summary tables of the doc).
void print_summary(const std::string& title, const std::vector<Sample>& samples) {
  std::vector<double> dir[3], strong[3], peaks, gene_peak_median, background, background_rate, diameters, spacing,
      tint_unexpressed, tint_expressed, tone, tissue, glass, thickness, dense_excess, dense_density, tint_dir[3],
      tissue_dir[3];
  int no_glass = 0, crops = 0;
  std::vector<std::vector<double>> edges;
  for (const Sample& s : samples) {
    const ImageFigures& f = s.figures;
    tissue.push_back(f.tissue_od);
    {
      const double mean = (f.tissue_colour[0] + f.tissue_colour[1] + f.tissue_colour[2]) / 3;
      if (mean > 0.01)
        for (int c = 0; c < 3; ++c) tissue_dir[c].push_back(f.tissue_colour[c] / mean);
    }
    glass.push_back(f.glass_fraction);
    if (s.kind != "section") {
      ++crops;
      if (f.glass_fraction < 0.01) ++no_glass;
    }
    if (!f.edge_profile.empty()) edges.push_back(f.edge_profile);
    tone.insert(tone.end(), f.tone_ratio.begin(), f.tone_ratio.end());
    background.insert(background.end(), f.background_peaks.begin(), f.background_peaks.end());
    if (s.expressed) {
      if (f.stain_direction[0] > 0)
        for (int c = 0; c < 3; ++c) dir[c].push_back(f.stain_direction[c]);
      if (f.strong_direction[0] > 0)
        for (int c = 0; c < 3; ++c) strong[c].push_back(f.strong_direction[c]);
      peaks.insert(peaks.end(), f.peaks.begin(), f.peaks.end());
      if (!f.peaks.empty()) gene_peak_median.push_back(quantile_of(f.peaks, 0.5));
      diameters.insert(diameters.end(), f.diameters_um.begin(), f.diameters_um.end());
      if (s.kind == "Purkinje" && f.spacing_um.size() >= 20) spacing.push_back(quantile_of(f.spacing_um, 0.5));
      if (f.dense_thickness_um > 0) {
        thickness.push_back(f.dense_thickness_um);
        dense_excess.push_back(f.dense_excess);
        if (f.dense_cells_per_mm2 > 0) dense_density.push_back(f.dense_cells_per_mm2);
      }
      tint_expressed.insert(tint_expressed.end(), f.block_excess.begin(), f.block_excess.end());
    } else if (s.kind != "section") {
      tint_unexpressed.push_back(quantile_of(f.block_excess, 0.99));
      for (int c = 0; c < 3; ++c) tint_dir[c].push_back(f.tint_direction[c]);
    }
    long above = 0;
    for (double b : f.background_peaks) above += b >= 0.25;
    // Tissue area ~ the blocks measured (each 50 µm square) when no better figure.
    const double area_mm2 = f.tone_ratio.size() * 0.0025;
    if (area_mm2 > 0.05) background_rate.push_back(above / area_mm2);
  }
  auto spread = [](const std::vector<double>& v) {
    if (v.empty()) return std::string("-");
    const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
    double mean = 0, var = 0;
    for (double x : v) mean += x;
    mean /= v.size();
    for (double x : v) var += (x - mean) * (x - mean);
    return fmt::format("mean {:.3f} sd {:.3f} range {:.3f}-{:.3f} (n {})", mean, std::sqrt(var / v.size()), *lo, *hi,
                       v.size());
  };
  std::cout << "\n## " << title << "\n";
  std::cout << fmt::format("stain direction (mean 1), expressing pixels: B {}\n                                         G {}\n                                         R {}\n",
                           spread(dir[0]), spread(dir[1]), spread(dir[2]));
  if (dir[0].size() >= 3) {
    // The main axis of the genes' stain directions (they sum to 3, so one axis carries most).
    cv::Mat data(static_cast<int>(dir[0].size()), 3, CV_64F);
    for (int i = 0; i < data.rows; ++i)
      for (int c = 0; c < 3; ++c) data.at<double>(i, c) = dir[c][i];
    cv::PCA pca(data, cv::Mat(), cv::PCA::DATA_AS_ROW);
    std::vector<double> along;
    for (int i = 0; i < data.rows; ++i) along.push_back(cv::Mat((data.row(i) - pca.mean) * pca.eigenvectors.row(0).t()).at<double>(0));
    std::cout << fmt::format("stain direction main axis (B G R) {:.3f} {:.3f} {:.3f}, {:.0f}% of the variance; position along it: {}\n",
                             pca.eigenvectors.at<double>(0, 0), pca.eigenvectors.at<double>(0, 1), pca.eigenvectors.at<double>(0, 2),
                             100 * pca.eigenvalues.at<double>(0) / cv::sum(pca.eigenvalues)[0], spread(along));
  }
  std::cout << fmt::format("stain direction, strongest 10% of cells:  B {}\n                                         G {}\n                                         R {}\n",
                           spread(strong[0]), spread(strong[1]), spread(strong[2]));
  std::cout << fmt::format("expressing peaks (OD excess) q10/q50/q90: {} (n {}); per-gene medians {}\n",
                           quantiles(peaks), peaks.size(), spread(gene_peak_median));
  {
    std::vector<double> high;
    for (double p : peaks)
      if (p >= 0.5) high.push_back(p);
    std::cout << fmt::format("expressing peaks >= 0.5: q10/q50/q90 {}; q99 {:.3f}\n", quantiles(high), quantile_of(high, 0.99));
  }
  std::cout << fmt::format("share of expressing peaks in [0.25,0.33) [0.33,0.42) >=0.42: ");
  {
    double n = peaks.size(), a = 0, b = 0, c = 0;
    for (double p : peaks) (p >= 0.42 ? c : p >= 0.33 ? b : a) += p >= 0.25;
    std::cout << fmt::format("{:.2f} {:.2f} {:.2f}; below 0.25 {:.2f}\n", a / n, b / n, c / n, 1 - (a + b + c) / n);
  }
  std::cout << fmt::format("background maxima (away from the mask) q50 {:.3f} q90 {:.3f} q99 {:.3f} q999 {:.3f}; >= 0.25 per mm² of tissue q10/q50/q90: {}\n",
                           quantile_of(background, 0.5), quantile_of(background, 0.9), quantile_of(background, 0.99),
                           quantile_of(background, 0.999), quantiles(background_rate, 1, "{:.1f}"));
  std::cout << fmt::format("isolated cells' half-peak diameter (um) q10/q50/q90: {} (n {})\n", quantiles(diameters, 1, "{:.1f}"),
                           diameters.size());
  std::cout << fmt::format("Purkinje genes: nearest expressing neighbour (um), per-gene medians: {}\n", spread(spacing));
  std::cout << fmt::format("dense part: thickness (um) {}\n            median excess {}\n            cells/mm² by integrated excess {}\n",
                           spread(thickness), spread(dense_excess), spread(dense_density));
  std::cout << fmt::format("tint: 50 um block excess q99, unexpressed genes: {}\n", spread(tint_unexpressed));
  std::cout << fmt::format("tint direction (top 5% blocks, unexpressed genes): B {} G {} R {}\n", quantile_of(tint_dir[0], 0.5),
                           quantile_of(tint_dir[1], 0.5), quantile_of(tint_dir[2], 0.5));
  std::cout << fmt::format("tint: 50 um block excess away from the mask, expressed genes q50/q99/q999: {:.3f} {:.3f} {:.3f}\n",
                           quantile_of(tint_expressed, 0.5), quantile_of(tint_expressed, 0.99),
                           quantile_of(tint_expressed, 0.999));
  std::cout << fmt::format("tissue tone, block median / image median q01/q05/q50/q95/q99: {:.2f} {:.2f} {:.2f} {:.2f} {:.2f}\n",
                           quantile_of(tone, 0.01), quantile_of(tone, 0.05), quantile_of(tone, 0.5),
                           quantile_of(tone, 0.95), quantile_of(tone, 0.99));
  std::cout << fmt::format("unstained tissue OD (reference median) per image: {}\n", spread(tissue));
  std::cout << fmt::format("unstained tissue colour (mean 1): B {} G {} R {}\n", spread(tissue_dir[0]), spread(tissue_dir[1]),
                           spread(tissue_dir[2]));
  std::cout << fmt::format("crops without glass (< 1% of blocks): {} of {}; glass share per image {}\n", no_glass, crops,
                           spread(glass));
  for (std::size_t e = 0; e < edges.size(); ++e) {
    std::cout << "edge shading (OD at distance - OD at 160-320 um), bins";
    for (std::size_t b = 0; b < edges[e].size(); ++b)
      std::cout << fmt::format(" {:.0f}-{:.0f}: {:+.3f}", geneatlas::bench::kEdgeBinsUm[b],
                               geneatlas::bench::kEdgeBinsUm[b + 1], edges[e][b]);
    std::cout << "\n";
  }
}

std::vector<Sample> measure_real(const fs::path& dir) {
  std::vector<Sample> samples;
  std::ifstream manifest(dir / "crops" / "manifest.csv");
  std::string line;
  std::getline(manifest, line);
  while (std::getline(manifest, line)) {
    std::stringstream in(line);
    std::vector<std::string> cols;
    for (std::string c; std::getline(in, c, ',');) cols.push_back(c);
    if (cols.size() < 8) continue;
    const cv::Mat image = cv::imread((dir / "crops" / cols[0]).string(), cv::IMREAD_COLOR);
    cv::Mat mask = cv::imread((dir / "crops" / cols[1]).string(), cv::IMREAD_GRAYSCALE);
    if (image.empty() || mask.empty()) continue;
    int bw = 0, bh = 0;
    std::sscanf(cols[7].c_str(), "%dx%d", &bw, &bh);
    const int shift = geneatlas::bench::best_mask_shift(image, mask);
    mask = geneatlas::bench::shift_x(mask, shift);
    Sample s;
    s.figures = geneatlas::bench::measure_image(cols[2], image, mask, std::stod(cols[6]), cv::Rect(0, 0, bw, bh));
    s.kind = cols[3];
    s.expressed = s.figures.mask_fraction >= 0.003;
    std::cerr << fmt::format("{}: mask shift {} px\n", cols[2], shift);
    samples.push_back(std::move(s));
  }
  const cv::Mat section = cv::imread((dir / "prox1" / "Prox1_section70.jpg").string(), cv::IMREAD_COLOR);
  if (!section.empty()) {
    Sample s;
    s.figures = geneatlas::bench::measure_image("Prox1_section70", section, cv::Mat(), 4.196);
    s.kind = "section";
    samples.push_back(std::move(s));
  }
  return samples;
}

// Phantom crops drawn like the real ones: section 6 at the real crops' pixel sizes, cut
// around HPF (700 x 470 px at 4.47 µm/px) or CB (560 x 500 px at 7.13 µm/px), genes that
// mark the region's dense layer and some absent ones; Allen's mask is replaced by the
// true expressing cells drawn as 8 µm discs. Per-level masks give the peaks per level.
std::vector<Sample> measure_phantoms(int count, bool cerebellum, std::vector<double> (&level_peaks)[4],
                                     const fs::path& save_dir) {
  using namespace geneatlas::phantom;
  static const PhantomGenerator generator(geneatlas::atlas::default_section(6));
  const DenseLayer marked = cerebellum ? DenseLayer::kPurkinje : DenseLayer::kDentateGranule;
  std::vector<std::uint64_t> genes, absent;
  for (std::uint64_t g = 1; g < 2000 && (static_cast<int>(genes.size()) < count || absent.size() < 2); ++g) {
    const Gene gene = make_gene(g, generator.facts());
    if (gene.programmes.size() == 1 && gene.programmes[0].kind == ProgrammeKind::kAbsent) {
      if (absent.size() < 2) absent.push_back(g);
    } else if (marks_layer(gene, marked) && static_cast<int>(genes.size()) < count) {
      genes.push_back(g);
    }
  }
  genes.insert(genes.end(), absent.begin(), absent.end());
  std::vector<Sample> samples;
  const double ps = cerebellum ? 7.13 : 4.47;
  const cv::Size crop = cerebellum ? cv::Size(560, 500) : cv::Size(700, 470);
  for (std::size_t i = 0; i < genes.size(); ++i) {
    PhantomOptions options;
    options.gene_seed = genes[i];
    options.seed = 100 + i;
    options.pixel_size_um = ps;
    options.min_width_px = options.min_height_px = 800;
    const Phantom full = generator.generate(options);
    const Phantom p = crop_phantom(full, region_crop_rect(full, cerebellum ? "CB" : "HPF", crop));
    cv::Mat mask = cv::Mat::zeros(p.image.size(), CV_8U), level_masks[4];
    for (auto& m : level_masks) m = cv::Mat::zeros(p.image.size(), CV_8U);
    // Allen's masks are solid over dense expression: cells drawn 8 µm wide.
    const int radius = std::max(1, static_cast<int>(std::lround(8 / ps)));
    for (const Cell& c : p.truth.cells) {
      if (c.level == ExpressionLevel::kNone) continue;
      const cv::Point at(static_cast<int>(c.pixel.x()), static_cast<int>(c.pixel.y()));
      cv::circle(mask, at, radius, 255, cv::FILLED);
      cv::circle(level_masks[static_cast<int>(c.level)], at, 0, 255, cv::FILLED);
    }
    const std::string name = fmt::format("phantom g{} s{}", options.gene_seed, options.seed);
    if (!save_dir.empty()) {
      const std::string stem = fmt::format("{}_g{}_s{}", cerebellum ? "cb" : "hpf", options.gene_seed, options.seed);
      cv::imwrite((save_dir / (stem + ".png")).string(), p.image);
      cv::imwrite((save_dir / (stem + ".mask.png")).string(), mask);
    }
    Sample s;
    s.figures = geneatlas::bench::measure_image(name, p.image, mask, ps);
    s.kind = cerebellum ? "Purkinje" : "dentate granule";
    s.expressed = s.figures.mask_fraction >= 0.003;
    samples.push_back(std::move(s));
    // Peaks per true level: the excess maxima at the cells' own pixels.
    for (int l = 1; l < 4; ++l) {
      cv::Mat grown;
      cv::dilate(level_masks[l], grown, cv::Mat());
      const ImageFigures f = geneatlas::bench::measure_image("", p.image, grown, ps);
      level_peaks[l].insert(level_peaks[l].end(), f.peaks.begin(), f.peaks.end());
    }
  }
  return samples;
}

void print_level_peaks(const std::vector<double> (&level_peaks)[4]) {
  static const char* names[4] = {"none", "low", "medium", "high"};
  for (int l = 1; l < 4; ++l) {
    int in_band = 0;
    // The bands of image::CellOptions (low_od, medium_od, high_od).
    const double lo = l == 1 ? 0.25 : l == 2 ? 0.33 : 0.42, hi = l == 1 ? 0.33 : l == 2 ? 0.42 : 1e9;
    for (double p : level_peaks[l]) in_band += p >= lo && p < hi;
    std::cout << fmt::format("phantom {} cells' peaks q10/q50/q90 {} (n {}), in the detector's band {:.3f}\n", names[l],
                             quantiles(level_peaks[l]), level_peaks[l].size(),
                             level_peaks[l].empty() ? 0.0 : static_cast<double>(in_band) / level_peaks[l].size());
  }
}

}  // namespace

int main(int argc, char** argv) {
  fs::path dir = "../shared/data/allen_ish";
  int phantoms = 6;
  fs::path save_dir;  // --save DIR: write the phantom crops and their masks there
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--phantoms" && i + 1 < argc) phantoms = std::stoi(argv[++i]);
    else if (a == "--no-real") dir.clear();
    else if (a == "--save" && i + 1 < argc) save_dir = argv[++i];
    else dir = a;
  }
  if (dir.empty()) {
  } else if (!fs::exists(dir / "crops" / "manifest.csv")) {
    std::cout << "real images: skipped, " << (dir / "crops" / "manifest.csv").string() << " is absent\n";
  } else {
    const std::vector<Sample> real = measure_real(dir);
    std::cout << "# Real Allen ISH images (" << dir.string() << ")\n";
    print_rows(real);
    std::vector<Sample> dentate, purkinje;
    for (const Sample& s : real) (s.kind == "Purkinje" ? purkinje : dentate).push_back(s);
    print_summary("real, all", real);
    print_summary("real, dentate crops (4.47 um/px) and the Prox1 section", dentate);
    print_summary("real, Purkinje crops (7.13 um/px)", purkinje);
  }
  if (phantoms > 0) {
    for (bool cerebellum : {false, true}) {
      std::vector<double> level_peaks[4];
      const std::vector<Sample> samples = measure_phantoms(phantoms, cerebellum, level_peaks, save_dir);
      std::cout << "\n# Phantoms " << (cerebellum ? "(CB crops, 7.13 um/px)" : "(HPF crops, 4.47 um/px)") << "\n";
      print_rows(samples);
      print_summary(cerebellum ? "phantom, CB crops" : "phantom, HPF crops", samples);
      print_level_peaks(level_peaks);
    }
  }
  return 0;
}
