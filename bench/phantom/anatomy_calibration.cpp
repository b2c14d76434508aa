// Measures the anatomy visible in the unstained tissue of the real Prox1 section (the
// background tint with the stained cells taken out, fit::background_tint, as the interior
// fit term reads it), for the phantoms' per-structure tint (docs/phantoms.md, "Anatomy in
// the tint").
//
//   phantom_anatomy_calibration [PROX1_JPG] [--save-tint PNG]
//
// The boxes below were placed by eye on the section (full-resolution pixels, 4.196 µm/px);
// each structure is compared with the box of tissue beside it ("against") and with the
// whole section's median tint. Also prints the tint along two vertical lines through the
// cortex (layer 1 under the surface, the corpus callosum above the hippocampus).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "geneatlas/fit/tint.h"
#include "geneatlas/image/analysis.h"

namespace fs = std::filesystem;
using namespace geneatlas;

namespace {

struct Box {
  const char* structure;
  cv::Rect box, against;  // full-resolution pixels
};

// x0, y0, width, height.
const std::vector<Box> kBoxes = {
    {"cerebellar granular layer (top lobule)", {2215, 455, 60, 40}, {2175, 700, 40, 40}},
    {"cerebellar granular layer (left lobule)", {2125, 800, 40, 50}, {2175, 700, 40, 40}},
    {"cerebellar granular layer (middle lobule)", {2345, 690, 20, 40}, {2175, 700, 40, 40}},
    {"cerebellar white matter (arbor vitae)", {2410, 820, 30, 50}, {2175, 700, 40, 40}},
    {"cerebellar molecular layer", {2175, 700, 40, 40}, {1330, 200, 60, 80}},
    {"cortex, layer 1", {1330, 150, 60, 22}, {1330, 200, 60, 80}},
    {"corpus callosum", {1330, 402, 60, 30}, {1330, 300, 60, 60}},
    {"striatum (caudoputamen, with fascicles)", {700, 850, 300, 250}, {1330, 200, 60, 80}},
    {"thalamus", {1300, 780, 200, 150}, {1330, 200, 60, 80}},
    {"medulla", {2500, 1300, 200, 150}, {1330, 200, 60, 80}},
    {"lateral ventricle", {1170, 780, 20, 40}, {1330, 200, 60, 80}},
};

double quantile(std::vector<float> v, double q) {
  if (v.empty()) return NAN;
  const auto at = v.begin() + static_cast<std::ptrdiff_t>(q * (v.size() - 1));
  std::nth_element(v.begin(), at, v.end());
  return *at;
}

std::vector<float> values(const fit::TintImage& tint, const cv::Rect& box) {
  std::vector<float> out;
  for (int y = box.y; y < box.y + box.height; y += tint.step)
    for (int x = box.x; x < box.x + box.width; x += tint.step) {
      const float v = tint.at(x + 0.5, y + 0.5);
      if (!std::isnan(v)) out.push_back(v);
    }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  fs::path file = fs::path(GENEATLAS_SHARED_DATA_DIR) / "allen_ish/prox1/Prox1_section70.jpg";
  std::string save_tint;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--save-tint" && i + 1 < argc) save_tint = argv[++i];
    else file = arg;
  }
  if (!fs::exists(file)) {
    std::fprintf(stderr, "no Prox1 section at %s: nothing measured\n", file.string().c_str());
    return 0;
  }
  const cv::Mat image = cv::imread(file.string(), cv::IMREAD_COLOR);
  constexpr double kPixelUm = 4.196;
  image::AnalysisOptions options;
  options.pixel_size_um = kPixelUm;
  const image::ImageAnalysis a = image::analyze_image(image, options);
  const fit::TintImage tint = fit::background_tint(a.flat.od, a.segmentation.tissue, a.cells.cells,
                                                   a.cells.dense_areas, kPixelUm);
  if (!save_tint.empty()) {  // 0 = glass .. 255 = twice the section's median
    cv::Mat picture;
    tint.od.convertTo(picture, CV_8U, 255 / 0.14);
    cv::imwrite(save_tint, picture);
  }
  std::vector<float> all;
  for (int v = 0; v < tint.od.rows; ++v)
    for (int u = 0; u < tint.od.cols; ++u)
      if (!std::isnan(tint.od.at<float>(v, u))) all.push_back(tint.od.at<float>(v, u));
  const double section_median = quantile(all, 0.5);
  std::printf("%s: %zu expressing cells detected and masked; tint pixel %d px; section tint q10 / q50 / q90 %.4f / %.4f / %.4f\n",
              file.filename().string().c_str(), a.cells.cells.size(), tint.step, quantile(all, 0.1), section_median,
              quantile(all, 0.9));
  std::printf("%-42s %8s %8s %8s %8s %10s %10s\n", "structure", "q10", "median", "q90", "against", "/against", "/section");
  for (const Box& b : kBoxes) {
    const std::vector<float> v = values(tint, b.box);
    const double m = quantile(v, 0.5), against = quantile(values(tint, b.against), 0.5);
    std::printf("%-42s %8.4f %8.4f %8.4f %8.4f %10.2f %10.2f\n", b.structure, quantile(v, 0.1), m, quantile(v, 0.9),
                against, m / against, m / section_median);
  }
  for (int x : {1470, 1350}) {
    std::printf("tint along x = %d, y = 120..460 (every 4 px = 17 µm; / section median):\n ", x);
    for (int y = 120; y <= 460; y += 4) {
      const float v = tint.at(x + 0.5, y + 0.5);
      std::printf(" %d:%.2f", y, v / section_median);
    }
    std::printf("\n");
  }
  return 0;
}
