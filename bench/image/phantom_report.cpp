// The image analysis measured on phantoms (issue 5, "Measured on phantoms"): normal
// phantoms of several default sections with random artefacts and bad-mode phantoms, each
// analysed and scored against its truth; prints one table (docs/image_analysis.md).
//
// Usage: image_phantom_report [NORMAL [BAD]]   (default 30 20)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fmt/format.h>
#include <vector>

#include "geneatlas/atlas/embedded.h"
#include "phantom_score.h"

namespace {

using namespace geneatlas;
using image::test::PhantomScore;

struct Totals {
  int images = 0, flagged = 0;
  double tissue_dice_min = 1, tissue_dice_sum = 0, outline_dice_min = 1, outline_dice_sum = 0;
  double distance_sum = 0, distance_max = 0, normal_median_sum = 0, normal_median_max = 0;
  image::test::CellScore cells;
  double f1_min = 1, level_accuracy_min = 1;
  std::vector<double> seconds;

  void add(const PhantomScore& s, double analysis_s) {
    ++images;
    flagged += s.flagged;
    tissue_dice_min = std::min(tissue_dice_min, s.tissue_dice);
    tissue_dice_sum += s.tissue_dice;
    outline_dice_min = std::min(outline_dice_min, s.outline_dice);
    outline_dice_sum += s.outline_dice;
    distance_sum += s.boundary.mean_distance_px;
    distance_max = std::max(distance_max, s.boundary.mean_distance_px);
    normal_median_sum += s.boundary.median_normal_error_deg;
    normal_median_max = std::max(normal_median_max, s.boundary.median_normal_error_deg);
    cells.truth += s.cells.truth;
    cells.detected += s.cells.detected;
    cells.matched += s.cells.matched;
    cells.level_correct += s.cells.level_correct;
    if (s.cells.truth > 0) {  // a gene silent in this section has no F1
      f1_min = std::min(f1_min, s.cells.f1());
      level_accuracy_min = std::min(level_accuracy_min, s.cells.level_accuracy());
    }
    seconds.push_back(analysis_s);
  }
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

void print_summary(const char* what, const Totals& t, const Totals& bad_totals, double radius_px) {
  std::printf("\n%s", fmt::format(
      "Summary over {} {} and {} bad-mode phantoms\n"
      "| measure | goal | mean | worst |\n|---|---|---|---|\n"
      "| tissue Dice (Segmentation::tissue vs true mask) | >= 0.99 | {:.4f} | {:.4f} |\n"
      "| outline Dice (Segmentation::mask vs true mask, holes filled) | - | {:.4f} | {:.4f} |\n"
      "| boundary mean distance to true boundary (px) | <= 1 | {:.3f} | {:.3f} |\n"
      "| boundary median normal angle error (deg) | <= 5 | {:.2f} | {:.2f} |\n"
      "| cell detection F1 (within {:.2f} px) | >= 0.9 | {:.3f} (pooled) | {:.3f} |\n"
      "| cell precision / recall (pooled) | - | {:.3f} / {:.3f} | - |\n"
      "| level accuracy on matched cells | >= 0.9 | {:.3f} (pooled) | {:.3f} |\n"
      "| normal phantoms flagged (false alarms) | - | {} of {} | - |\n"
      "| bad-mode phantoms flagged | >= 95% | {} of {} ({:.0f}%) | - |\n"
      "| analysis time per image (s, median / max) | - | {:.3f} | {:.3f} |\n",
      t.images, what, bad_totals.images,
      t.tissue_dice_sum / t.images, t.tissue_dice_min, t.outline_dice_sum / t.images,
      t.outline_dice_min, t.distance_sum / t.images, t.distance_max,
      t.normal_median_sum / t.images, t.normal_median_max, radius_px, t.cells.f1(), t.f1_min,
      t.cells.precision(), t.cells.recall(), t.cells.level_accuracy(), t.level_accuracy_min,
      t.flagged, t.images, bad_totals.flagged, bad_totals.images,
      bad_totals.images ? 100.0 * bad_totals.flagged / bad_totals.images : 0.0, median(t.seconds),
      t.seconds.empty() ? 0 : *std::max_element(t.seconds.begin(), t.seconds.end())).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  const int normal = argc > 1 ? std::atoi(argv[1]) : 30;
  const int bad = argc > 2 ? std::atoi(argv[2]) : 20;
  const std::vector<atlas::Atlas>& set = atlas::default_atlas_set();
  // Three sections spread over the embedded set.
  std::vector<phantom::PhantomGenerator> generators;
  for (std::size_t k : {std::size_t{0}, set.size() / 2, set.size() - 1})
    if (generators.empty() || generators.back().atlas().section != set[k].section)
      generators.emplace_back(set[k]);

  const image::AnalysisOptions analysis_options;
  const double radius_px =
      analysis_options.cells.cell_diameter_um / 2 / analysis_options.pixel_size_um;
  Totals normal_totals, unflagged_totals, bad_totals;  // unflagged: normal ones not flagged
  std::printf("%-6s %4s %5s %8s %-40s %7s %7s %6s %6s %6s %6s %4s %6s\n", "kind", "sect", "gene",
              "seed", "artefacts", "dice", "outline", "dist", "angle", "F1", "level", "flag",
              "time_s");
  for (int i = 0; i < normal + bad; ++i) {
    const bool is_bad = i >= normal;
    const phantom::PhantomGenerator& generator = generators[i % generators.size()];
    phantom::PhantomOptions options;
    options.gene_seed = 1 + i;
    options.seed = 1000 + i;
    options.artefacts = phantom::Artefacts::random(options.seed);
    options.artefacts.bad = is_bad;
    const phantom::Phantom p = generator.generate(options);
    const auto start = std::chrono::steady_clock::now();
    const image::ImageAnalysis analysis = image::analyze_image(p.image, analysis_options);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const PhantomScore s = image::test::score_phantom(analysis, p, radius_px);
    (is_bad ? bad_totals : normal_totals).add(s, seconds);
    if (!is_bad && !s.flagged) unflagged_totals.add(s, seconds);
    std::printf("%-6s %4d %5llu %8llu %-40s %7.4f %7.4f %6.3f %6.2f %6.3f %6.3f %4s %6.3f\n",
                is_bad ? "bad" : "normal", generator.atlas().section,
                static_cast<unsigned long long>(options.gene_seed),
                static_cast<unsigned long long>(options.seed),
                options.artefacts.to_string().c_str(), s.tissue_dice, s.outline_dice,
                s.boundary.mean_distance_px, s.boundary.median_normal_error_deg, s.cells.f1(),
                s.cells.level_accuracy(), s.flagged ? "yes" : "no", seconds);
    std::fflush(stdout);
  }

  print_summary("normal phantoms", normal_totals, bad_totals, radius_px);
  print_summary("normal phantoms the analysis did not flag", unflagged_totals, bad_totals,
                radius_px);
  return 0;
}
